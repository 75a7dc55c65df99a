"""Study files: a small TOML declaration of an ensemble, parsed into a plain dataclass.

A study names the system sizes, the packings per size (seeds), the dphi list, the boundary
sizes and centres, and the measurements to take. Every table but ``[packings]`` is
optional; a measurement runs only when its ``[measure.NAME]`` table is present.

.. code-block:: toml

    name = "quick"

    [packings]
    n = [30, 60, 120]            # system sizes N
    seeds = 4                    # packings per N: seeds seed_start .. seed_start + 3
    seed_start = 1               # (or seeds = [1, 5, 9], an explicit list)
    large_fraction = "1/3"       # a float or a fraction string (default 1/3; 1/2 in 3D)
    dphi = [0.001, 0.01, 0.1]
    # dim = 2                    # 3: sphere packings (periodic cube, cubic regions)
    # grain_aspect = [1.2, 1.5]  # ellipses (2D) of these aspect ratios (semi-major/minor)
    # shape = "ellipse"          # optional: names the grain ("disk", "sphere", "ellipse");
    #                            # it must agree with dim and grain_aspect
    # box_aspect = 1.0           # the box's Lx / Ly (default 1)
    # size_ratio = 1.4, tol = 1e-12, jamming_tol = 1e-7, format = "npz" ("gsd")
    # protocol = "compress"      # or "decompress", or both: ["compress", "decompress"]
    # search = "secant"          # phi_J search: "bisection" (when not named), "secant",
    #                            # "auto" (bisection up to N = 4096, secant above)
    # friction = [0.1, 1.0]      # frictional disks from LAMMPS (the lammps extra) with these
    # pressure = [0.01, 0.001]   # Coulomb mu, compressed to these pressures P / kn; instead
    #                            # of dphi (docs/friction.md, "Studies")

    [boundaries]
    sizes = "all"                # every integer below min(L), then max(L); a list; or
                                 # "events" (nullity only: every entry size, exact R0)
    step = 1.0                   # the grid of "all": multiples of step below min(L)
    centers = 1                  # per packing: the box centre, then seeded random ones
    center_seed = 0

    [measure.nullity]            # dn(R), n - 2m, R0 (exact frontal pass)
    method = "auto"

    [measure.terms]              # correction terms dn_local, dn_iso, 3k, glue, special

    [measure.correlation]        # C(R), eta(R) by force network ensemble sampling
    seconds = 5.0                # budget per region (and/or target_se = 0.002)
    sizes = [4, 8, 12]           # any measurement may override sizes, centers, n, dphi

With ``friction`` a trajectory is one (N, seed, mu): one LAMMPS compression from the seed's
random start to every listed pressure, each from that same start; the states are the
pressures, in increasing order, where a frictionless study has its dphis. A measurement
then narrows the study with ``pressure`` and ``friction`` (not ``dphi``), and the FIRE keys
(``dphi``, ``protocol``, ``search``, ``tol``, ``jamming_tol``, ``dim = 3``, ellipses, a box
aspect) are refused. ``friction = [0.0]`` gives LAMMPS's frictionless disks.

``aspect`` is the older name of ``grain_aspect`` and still reads the same (studies and
stores written with it are the same study); giving both with different values is a
:class:`~rigidpts.errors.StudyError`.

Validation errors are :class:`~rigidpts.errors.StudyError` (also a ``ValueError``) with the
offending key in the message.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from rigidpts.errors import StudyError, renamed, show

__all__ = ["StudySpec", "MeasureSpec", "parse_spec", "load_spec", "SELECTION_KEYS",
           "canonical_study", "study_differences"]

SELECTION_KEYS = ("sizes", "centers", "n", "dphi", "pressure", "friction")
"""Keys any ``[measure.NAME]`` table may use to narrow the study for that measurement
(``dphi`` in a frictionless study, ``pressure`` and ``friction`` in a frictional one)."""

_PACKING_KEYS = {"n", "seeds", "seed_start", "large_fraction", "dphi", "size_ratio", "tol",
                 "jamming_tol", "format", "protocol", "dim", "grain_aspect", "aspect",
                 "box_aspect", "shape", "search", "friction", "pressure"}
# keys of the FIRE generator, which a frictional (LAMMPS) study does not use
_FIRE_KEYS = ("dphi", "protocol", "search", "tol", "jamming_tol", "grain_aspect", "aspect")
_SHAPES = ("disk", "sphere", "ellipse")
_BOUNDARY_KEYS = {"sizes", "step", "centers", "center_seed"}
_TOP_KEYS = {"name", "description", "packings", "boundaries", "measure"}


@dataclass(frozen=True)
class MeasureSpec:
    """One measurement of a study: its name, parameters and the part of the study it covers.

    ``sizes`` is ``"all"``, ``{"step": h}`` (the grid of multiples of ``h`` below ``min(L)``,
    then ``max(L)``) or a tuple of floats; ``n`` and ``dphi`` (or, in a frictional study,
    ``pressure`` and ``friction``) are the subsets it runs on.
    """

    name: str
    params: dict[str, Any]
    sizes: str | dict[str, float] | tuple[float, ...]
    centers: int
    n: tuple[int, ...]
    dphi: tuple[float, ...]
    biases: tuple[str, ...] = ("flat",)  # correlation only: the measures sampled
    pressure: tuple[float, ...] = ()  # frictional studies: the pressures it runs on
    friction: tuple[float, ...] = ()  # frictional studies: the mu it runs on

    @property
    def states(self) -> tuple[float, ...]:
        """The states it runs on: its dphis, or its pressures in a frictional study."""
        return self.pressure if self.friction else self.dphi


@dataclass(frozen=True)
class StudySpec:
    """A parsed study file (see the module docstring for the TOML layout).

    ``grain_aspect`` holds the ellipse aspect ratios (None: disks or spheres) and
    ``box_aspect`` the box's ``Lx / Ly``; :attr:`shape` names the grain. A frictional study
    has ``friction`` (the Coulomb mu, None otherwise) and ``pressure``, and ``dphi = ()``.
    """

    name: str
    n: tuple[int, ...]
    seeds: tuple[int, ...]
    large_fraction: float
    dphi: tuple[float, ...]
    sizes: str | dict[str, float] | tuple[float, ...] = "all"
    centers: int = 1
    center_seed: int = 0
    size_ratio: float = 1.4
    tol: float = 1e-12
    jamming_tol: float = 1e-7
    protocols: tuple[str, ...] = ("compress",)
    format: str = "npz"
    dim: int = 2
    grain_aspect: tuple[float, ...] | None = None
    box_aspect: float = 1.0
    # None: not named, the bisection (what every study before ran; task ids unchanged)
    search: str | None = None
    measurements: tuple[MeasureSpec, ...] = ()
    description: str = ""
    friction: tuple[float, ...] | None = None
    pressure: tuple[float, ...] = ()
    source: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def frictional(self) -> bool:
        """Frictional disks from LAMMPS (``friction`` given)."""
        return self.friction is not None

    @property
    def states(self) -> tuple[float, ...]:
        """The states of a trajectory, in frame order: the dphis, or the pressures of a
        frictional study."""
        return self.pressure if self.frictional else self.dphi

    @property
    def shape(self) -> str:
        """The grain: ``"ellipse"`` with ``grain_aspect``, else ``"disk"`` (2D) or
        ``"sphere"`` (3D); ``"frictional-disk"`` in a frictional study."""
        if self.frictional:
            return "frictional-disk"
        if self.grain_aspect is not None:
            return "ellipse"
        return "disk" if self.dim == 2 else "sphere"

    @property
    def ellipse_aspect(self) -> tuple[float, ...] | None:
        """Alias of :attr:`grain_aspect` (its earlier name), read-only."""
        return self.grain_aspect

    @property
    def protocol(self) -> str:
        """The first protocol: the baseline of the analysis when a study has both."""
        return self.protocols[0]

    def measurement(self, name: str) -> MeasureSpec | None:
        """The :class:`MeasureSpec` called ``name``, or None when the study does not take it."""
        return next((m for m in self.measurements if m.name == name), None)




def _fail(key: str, msg: str) -> None:
    raise StudyError(f"study: {key}: {msg}")


def _int_list(key: str, value: Any, minimum: int) -> tuple[int, ...]:
    values = value if isinstance(value, list) else [value]
    if not values:
        _fail(key, "must not be empty")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            _fail(key, f"expected integers >= {minimum}, got {show(v)}")
        out.append(int(v))
    if len(set(out)) != len(out):
        _fail(key, f"duplicates in {out}")
    return tuple(out)


def _positive(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _fail(key, f"expected a number, got {show(value)}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        _fail(key, f"expected a positive finite number, got {show(value)}")
    return v


def _dphis(key: str, value: Any, ellipses: bool = False) -> tuple[float, ...]:
    from rigidpts.generate.jamming import DPHI_MAX, ELLIPSE_DPHI_MAX

    values = value if isinstance(value, list) else [value]
    if not values:
        _fail(key, "must not be empty")
    out = sorted({_positive(key, v) for v in values})
    top = ELLIPSE_DPHI_MAX if ellipses else DPHI_MAX
    if out[-1] > top:
        _fail(key, f"dphi must lie in (0, {top:g}], got {out[-1]}"
              + ("" if ellipses else " (ellipses, with grain_aspect: up to 1)"))
    return tuple(out)


def _sizes(key: str, value: Any) -> str | tuple[float, ...]:
    if value in ("all", "events"):
        return value
    if not isinstance(value, list) or not value:
        _fail(key, f'expected "all", "events" or a non-empty list of sizes, got {show(value)}')
    return tuple(sorted({_positive(key, v) for v in value}))


PROTOCOLS = ("compress", "decompress")


def _protocols(value: Any) -> tuple[str, ...]:
    """``"compress"``, ``"decompress"`` or a list of both (each trajectory seed runs under
    every protocol listed; the first is the analysis baseline)."""
    items = value if isinstance(value, list) else [value]
    if not items or any(v not in PROTOCOLS for v in items) or len(set(items)) != len(items):
        _fail("packings.protocol", f'must be "compress", "decompress" or a list of distinct '
              f'ones, got {show(value)}')
    return tuple(items)


def _fraction(key: str, value: Any) -> float:
    try:
        v = float(Fraction(value)) if isinstance(value, str) else float(value)
    except (ValueError, ZeroDivisionError, TypeError):
        _fail(key, f"expected a number or a fraction string, got {show(value)}")
    if isinstance(value, bool) or not (0.0 <= v <= 1.0):
        _fail(key, f"must lie in [0, 1], got {show(value)}")
    return v


def _unknown(where: str, table: dict, allowed: set[str]) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        _fail(where, f"unknown key(s) {', '.join(extra)}; allowed: {', '.join(sorted(allowed))}")


def _measure(name: str, table: Any, base: dict[str, Any]) -> MeasureSpec:
    from rigidpts.study.measurements import measurement_params

    where = f"measure.{name}"
    if not isinstance(table, dict):
        _fail(where, "must be a table")
    sel = {k: table[k] for k in SELECTION_KEYS if k in table}
    biases = _biases(where, table["bias"]) if "bias" in table else ("flat",)
    if "bias" in table and name != "correlation":
        _fail(f"{where}.bias", "is for [measure.correlation] only (the measure it samples)")
    frictional = base["friction"] is not None
    for key in (("dphi",) if frictional else ("pressure", "friction")):
        if key in sel:
            _fail(f"{where}.{key}", "narrows a frictionless study (packings.dphi)"
                  if key == "dphi" else "narrows a frictional study (packings.friction)")
    if frictional and any(b.startswith("energy") for b in biases):
        _fail(f"{where}.bias", "energy:BETA is not defined on frictional regions (a"
              " contact's elastic energy weighs ft by kn/kt): use tilt, gauss or shear")
    params = measurement_params(name, {k: v for k, v in table.items()
                                       if k not in sel and k != "bias"})
    n = _int_list(f"{where}.n", sel["n"], 2) if "n" in sel else base["n"]
    dphi = (_dphis(f"{where}.dphi", sel["dphi"], ellipses=True) if "dphi" in sel
            else base["dphi"])  # (a subset of packings.dphi, checked against it below)
    pressure = (_positives(f"{where}.pressure", sel["pressure"]) if "pressure" in sel
                else base["pressure"])
    friction = (_frictions(f"{where}.friction", sel["friction"]) if "friction" in sel
                else base["friction"] or ())
    if not set(n) <= set(base["n"]):
        _fail(f"{where}.n", f"{sorted(set(n) - set(base['n']))} not in packings.n")
    for key, got in (("dphi", dphi), ("pressure", pressure), ("friction", friction)):
        if not set(got) <= set(base[key] or ()):
            _fail(f"{where}.{key}", f"{sorted(set(got) - set(base[key]))} not in"
                  f" packings.{key}")
    centers = (_int_list(f"{where}.centers", sel["centers"], 1)[0] if "centers" in sel
               else base["centers"])
    sizes = _sizes(f"{where}.sizes", sel["sizes"]) if "sizes" in sel else base["sizes"]
    if sizes == "all" and base["step"] != 1.0:
        sizes = {"step": base["step"]}
    if sizes == "events" and name != "nullity":
        # one region per grain entry: affordable for rank sweeps, not for sampling or terms
        _fail(f"{where}.sizes", '"events" is for [measure.nullity] only; give this '
              'measurement its own sizes ("all", a step or a list)')
    return MeasureSpec(name, params, sizes, centers, tuple(sorted(n)), dphi, biases,
                       pressure, friction)


def _positives(key: str, value: Any) -> tuple[float, ...]:
    """Distinct positive numbers (one or a list), in increasing order."""
    values = value if isinstance(value, list) else [value]
    if not values:
        _fail(key, "must not be empty")
    return tuple(sorted({_positive(key, v) for v in values}))


def _frictions(key: str, value: Any) -> tuple[float, ...]:
    """Coulomb coefficients mu >= 0 (one or a list), distinct, in increasing order."""
    values = value if isinstance(value, list) else [value]
    if not values:
        _fail(key, "must not be empty")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v >= 0):
            _fail(key, f"expected friction coefficients mu >= 0, got {show(v)}")
    if len({float(v) for v in values}) != len(values):
        _fail(key, f"duplicates in {values}")
    return tuple(sorted(float(v) for v in values))


def _frictional_packings(pk: dict[str, Any]) -> tuple[tuple[float, ...] | None,
                                                     tuple[float, ...]]:
    """``packings.friction`` and ``packings.pressure`` checked against the rest of the
    table: (mu values or None, pressures)."""
    if "friction" not in pk:
        if "pressure" in pk:
            _fail("packings.pressure", "sets the target pressures of frictional packings:"
                  " it needs friction = [mu, ...] (frictionless packings are made at dphi)")
        return None, ()
    friction = _frictions("packings.friction", pk["friction"])
    if "pressure" not in pk:
        _fail("packings.pressure", "is required with friction: the target pressures P / kn"
              " (frictional packings are compressed to a pressure, not to a dphi)")
    for key in _FIRE_KEYS:
        if key in pk:
            _fail(f"packings.{key}", "does not go with friction: frictional disks are"
                  " compressed by LAMMPS to the pressures of packings.pressure")
    if pk.get("dim", 2) != 2:
        _fail("packings.dim", "frictional packings are 2D disks: remove dim")
    if pk.get("shape", "disk") != "disk":
        _fail("packings.shape", f"frictional packings are disks, got {show(pk['shape'])}")
    if _positive("packings.box_aspect", pk.get("box_aspect", 1.0)) != 1.0:
        _fail("packings.box_aspect", "frictional packings are made in a square box")
    return friction, _positives("packings.pressure", pk["pressure"])


def _biases(where: str, value: Any) -> tuple[str, ...]:
    """``bias = "tilt:1"`` or a list of measures (:func:`rigidpts.sampling.bias.parse_bias`),
    normalised (``"tilt:1.0"`` is ``"tilt:1"``), in the order given, without repeats."""
    from rigidpts.errors import ParameterError
    from rigidpts.sampling.bias import parse_bias

    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items:
        _fail(f"{where}.bias", f"expected a measure or a non-empty list of them, got {value!r}")
    out: list[str] = []
    for item in items:
        try:
            b = str(parse_bias(item))
        except ParameterError as exc:
            _fail(f"{where}.bias", str(exc))
        if b not in out:
            out.append(b)
    return tuple(out)


def _grain_aspects(pk: dict[str, Any], dim: int) -> tuple[float, ...] | None:
    """``packings.grain_aspect`` (or its alias ``packings.aspect``) checked against ``dim``
    and ``packings.shape``: the ellipse aspect ratios, or None for disks and spheres."""
    key = "packings.aspect" if "grain_aspect" not in pk and "aspect" in pk \
        else "packings.grain_aspect"  # messages name the key the file uses
    aspect = renamed("packings.grain_aspect", pk.get("grain_aspect"), "packings.aspect",
                     pk.get("aspect"), error=StudyError)
    if aspect is not None:
        values = aspect if isinstance(aspect, list) else [aspect]
        if not values or len(set(values)) != len(values) or any(
                isinstance(a, bool) or not isinstance(a, int | float)
                or not (math.isfinite(a) and a >= 1.0) for a in values):
            _fail(key, "must be an ellipse aspect ratio >= 1 or a list of"
                  f" distinct ones, got {aspect!r}")
        if dim != 2:
            _fail(key, "ellipses are two-dimensional: remove dim = 3")
        aspect = tuple(float(a) for a in values)
    shape = pk.get("shape")
    if shape is not None:
        made = "ellipse" if aspect is not None else "disk" if dim == 2 else "sphere"
        if shape not in _SHAPES:
            _fail("packings.shape", f'must be "disk", "sphere" or "ellipse", got {show(shape)}')
        if shape == "ellipse" and dim != 2:
            _fail("packings.shape", "ellipses are two-dimensional: remove dim = 3")
        if shape == "ellipse" and aspect is None:
            _fail("packings.shape", '"ellipse" needs grain_aspect = A or a list (semi-major'
                  " over semi-minor axis, >= 1)")
        if shape != made:
            _fail("packings.shape", f"{show(shape)} does not go with dim = {dim}"
                  + (f" and {key.split('.')[1]} = {show(list(aspect))}" if aspect else "")
                  + ": disks are 2D, spheres 3D, ellipses 2D with grain_aspect")
    return aspect


def parse_spec(data: dict[str, Any], default_name: str = "study") -> StudySpec:
    """A :class:`StudySpec` from the parsed TOML tables.

    Examples
    --------
    >>> spec = parse_spec({"packings": {"n": [30, 60], "seeds": 2, "dphi": [0.1, 0.01]},
    ...                    "measure": {"nullity": {}}})
    >>> spec.n, spec.seeds, spec.dphi, [m.name for m in spec.measurements]
    ((30, 60), (1, 2), (0.01, 0.1), ['nullity'])
    >>> parse_spec({"packings": {"n": [30], "seeds": 1, "dphi": [0.5]}})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.StudyError: study: packings.dphi: dphi must lie in (0, 0.3], got 0.5 ...
    >>> parse_spec({"packings": {"n": [30], "seeds": 1, "dphi": [0.5], "grain_aspect": 2},
    ...             "measure": {"nullity": {}}}).dphi   # ellipses go further
    (0.5,)
    """
    _unknown("top level", data, _TOP_KEYS)
    pk = data.get("packings")
    if not isinstance(pk, dict):
        _fail("packings", "the [packings] table is required")
    _unknown("packings", pk, _PACKING_KEYS)
    friction, pressure = _frictional_packings(pk)
    for key in ("n", "seeds") if friction is not None else ("n", "seeds", "dphi"):
        if key not in pk:
            _fail(f"packings.{key}", "is required")
    n = tuple(sorted(_int_list("packings.n", pk["n"], 2)))
    start = pk.get("seed_start", 1)
    if isinstance(pk["seeds"], list):
        seeds = _int_list("packings.seeds", pk["seeds"], 0)
    else:
        count = _int_list("packings.seeds", pk["seeds"], 1)[0]
        start = _int_list("packings.seed_start", start, 0)[0]
        seeds = tuple(range(start, start + count))
    fmt = pk.get("format", "npz")
    if fmt not in ("npz", "gsd"):
        _fail("packings.format", f'must be "npz" or "gsd", got {fmt!r}')
    # a frictional study's one preparation is LAMMPS's compression to a pressure
    protocols = ("lammps",) if friction is not None else \
        _protocols(pk.get("protocol", "compress"))
    dim = pk.get("dim", 2)
    if dim not in (2, 3) or isinstance(dim, bool):
        _fail("packings.dim", f"must be 2 (disks) or 3 (spheres), got {dim!r}")
    aspect = _grain_aspects(pk, dim)
    box_aspect = _positive("packings.box_aspect", pk.get("box_aspect", 1.0))
    search = pk.get("search")
    if search is not None and search not in ("auto", "bisection", "secant"):
        _fail("packings.search", f'must be "auto", "bisection" or "secant", got {search!r}')
    bd = data.get("boundaries", {})
    if not isinstance(bd, dict):
        _fail("boundaries", "must be a table")
    _unknown("boundaries", bd, _BOUNDARY_KEYS)
    base = {
        "n": n,
        "dphi": (() if friction is not None
                 else _dphis("packings.dphi", pk["dphi"], ellipses=aspect is not None)),
        "pressure": pressure,
        "friction": friction,
        "sizes": _sizes("boundaries.sizes", bd.get("sizes", "all")),
        "step": _positive("boundaries.step", bd.get("step", 1.0)),
        "centers": _int_list("boundaries.centers", bd.get("centers", 1), 1)[0],
    }
    if "step" in bd and base["sizes"] != "all":
        _fail("boundaries.step", 'sets the grid of sizes = "all"; give one or the other')
    measure = data.get("measure", {})
    if not isinstance(measure, dict):
        _fail("measure", "must be a table of [measure.NAME] tables")
    measurements = tuple(_measure(k, v, base) for k, v in measure.items())
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        _fail("name", f"must be a non-empty string, got {name!r}")
    return StudySpec(
        name=name,
        n=n,
        seeds=seeds,
        large_fraction=_fraction("packings.large_fraction",
                                 pk.get("large_fraction", "1/3" if dim == 2 else "1/2")),
        dphi=base["dphi"],
        sizes=({"step": base["step"]} if base["sizes"] == "all" and base["step"] != 1.0
               else base["sizes"]),
        centers=base["centers"],
        center_seed=_int_list("boundaries.center_seed", bd.get("center_seed", 0), 0)[0],
        size_ratio=_positive("packings.size_ratio", pk.get("size_ratio", 1.4)),
        tol=_positive("packings.tol", pk.get("tol", 1e-12)),
        jamming_tol=_positive("packings.jamming_tol", pk.get("jamming_tol", 1e-7)),
        protocols=protocols,
        format=fmt,
        dim=dim,
        grain_aspect=aspect,
        box_aspect=box_aspect,
        search=search,
        measurements=measurements,
        description=str(data.get("description", "")),
        friction=friction,
        pressure=pressure,
        source=data,
    )


def load_spec(path: str | Path) -> StudySpec:
    """Parse a study file; the study's name defaults to the file's stem.

    Raises
    ------
    FileNotFoundError
        No such file.
    StudyError
        Not valid TOML, or a key with a bad value (the message names it); a ``ValueError``.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"study: {path}: not valid TOML: {exc}") from exc
    return parse_spec(data, default_name=path.stem)


def canonical_study(spec: StudySpec) -> dict[str, Any]:
    """What makes a study *the same study*: its name and every parsed value that enters a
    task id, defaults filled in and lists normalised (a plain JSON-able dict).

    Left out: ``description`` (free text) and everything about the file itself (comments,
    key order, defaults written out or not, ``seeds = 2`` against ``seeds = [1, 2]``). The
    run's own options (workers, back-end, ``max_tasks``, ``max_seconds``) are not in the
    study file and never count.

    Examples
    --------
    >>> a = parse_spec({"packings": {"n": [30], "seeds": 2, "dphi": [0.1]}})
    >>> b = parse_spec({"packings": {"n": [30], "seeds": [1, 2], "dphi": 0.1,
    ...                              "tol": 1e-12}, "description": "the same study"})
    >>> canonical_study(a) == canonical_study(b)
    True
    """
    def plain(v: Any) -> Any:
        return list(v) if isinstance(v, tuple) else dict(v) if isinstance(v, dict) else v

    if spec.frictional:
        return _canonical_frictional(spec, plain)
    return {
        "name": spec.name,
        "packings": {"n": list(spec.n), "seeds": list(spec.seeds),
                     "large_fraction": spec.large_fraction, "dphi": list(spec.dphi),
                     "size_ratio": spec.size_ratio, "tol": spec.tol,
                     "jamming_tol": spec.jamming_tol,
                     # one protocol stays a string: studies written before lists compare equal
                     "protocol": (spec.protocol if len(spec.protocols) == 1
                                  else list(spec.protocols)),
                     "format": spec.format,
                     # 2D stays implicit: studies written before dim compare equal
                     **({} if spec.dim == 2 else {"dim": spec.dim}),
                     # the grain aspect keeps its first key, "aspect": studies written
                     # with it (and their stores) stay the same study
                     **({} if spec.grain_aspect is None
                        else {"aspect": list(spec.grain_aspect)}),
                     # a square box stays implicit: studies before box_aspect compare equal
                     **({} if spec.box_aspect == 1.0 else {"box_aspect": spec.box_aspect}),
                     # a search not named stays implicit: studies before it compare equal
                     **({} if spec.search is None else {"search": spec.search})},
        "boundaries": {"sizes": plain(spec.sizes), "centers": spec.centers,
                       "center_seed": spec.center_seed},
        "measure": {m.name: {"params": dict(m.params), "sizes": plain(m.sizes),
                             "centers": m.centers, "n": list(m.n), "dphi": list(m.dphi),
                             # flat alone stays implicit: studies before biases compare equal
                             **({} if m.biases == ("flat",) else {"bias": list(m.biases)})}
                    for m in spec.measurements},
    }


def _canonical_frictional(spec: StudySpec, plain: Any) -> dict[str, Any]:
    """:func:`canonical_study` of a frictional study (its own keys: no FIRE settings)."""
    return {
        "name": spec.name,
        "packings": {"n": list(spec.n), "seeds": list(spec.seeds),
                     "large_fraction": spec.large_fraction, "size_ratio": spec.size_ratio,
                     "friction": list(spec.friction or ()), "pressure": list(spec.pressure),
                     "format": spec.format},
        "boundaries": {"sizes": plain(spec.sizes), "centers": spec.centers,
                       "center_seed": spec.center_seed},
        "measure": {m.name: {"params": dict(m.params), "sizes": plain(m.sizes),
                             "centers": m.centers, "n": list(m.n),
                             "pressure": list(m.pressure), "friction": list(m.friction),
                             **({} if m.biases == ("flat",) else {"bias": list(m.biases)})}
                    for m in spec.measurements},
    }


def _text(value: Any, limit: int = 60) -> str:
    import json

    out = json.dumps(value, sort_keys=True)
    return out if len(out) <= limit else out[:limit - 3] + "..."


def _diff(a: Any, b: Any, path: str) -> list[str]:
    if not (isinstance(a, dict) and isinstance(b, dict)):
        return [] if a == b else [f"{path}: {_text(a)} -> {_text(b)}"]
    out = []
    for key in sorted(set(a) | set(b)):
        where = f"{path}.{key}" if path else key
        if key not in a:
            out.append(f"{where}: added")
        elif key not in b:
            out.append(f"{where}: removed")
        else:
            out += _diff(a[key], b[key], where)
    return out


def study_differences(old: StudySpec, new: StudySpec) -> list[str]:
    """Where ``new`` differs from ``old`` as a study (:func:`canonical_study`), one line per
    differing key: ``"packings.seeds: [1, 2] -> [1, 2, 3]"``; empty when they are the same.

    Examples
    --------
    >>> a = parse_spec({"packings": {"n": [30], "seeds": 2, "dphi": [0.1]}})
    >>> b = parse_spec({"packings": {"n": [30], "seeds": 3, "dphi": [0.1]},
    ...                 "measure": {"nullity": {}}})
    >>> study_differences(a, b)
    ['measure.nullity: added', 'packings.seeds: [1, 2] -> [1, 2, 3]']
    """
    return _diff(canonical_study(old), canonical_study(new), "")
