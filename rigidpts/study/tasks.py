"""Tasks of a study: stable ids from their inputs, expansion of a spec, and execution.

Two kinds of task:

- a *packing* task generates one trajectory (one N, one seed, every dphi of the study, all
  from one quench) and returns its packings and one summary row per dphi;
- a *measure* task runs one measurement on one packing (one dphi) at one centre over its
  list of sizes (one nullity sweep, one terms sweep, or the sampler runs of one centre)
  and returns one row per size; none for a state that unjammed (no contact left once
  rattlers are removed: the packing table has ``jammed = False``).

Task ids. ``task_id(inputs)`` is the first 16 hex digits of the SHA-256 of the canonical
JSON (sorted keys, no spaces, ``repr`` floats) of the task's inputs together with
:data:`COMPAT`, the ``major.minor`` of the rigidpts version. Inputs hold everything that
determines the output: the generator's parameters, the full dphi list of the trajectory
(states are compressed in sequence, so each depends on the ones before), the packing task's
id, the fractional centre, the sizes and the measurement's parameters and ``schema``. So a
patch release reuses finished tasks, a minor release (or a measurement's ``schema`` bump)
recomputes them, and a study extended by seeds, sizes of N or measurements redoes only
the new tasks. Every row also records the full ``rigidpts_version`` that produced it.

Execution is pure (no files): :func:`execute` takes the task and, for a measurement, its
packing, and returns a :class:`TaskResult`. The runner writes it to the store.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from typing import Any

from rigidpts import __version__
from rigidpts.study.spec import StudySpec

__all__ = ["COMPAT", "PACKING_SCHEMA", "Task", "TaskResult", "canonical_json", "task_id",
           "center_fractions", "packing_tasks", "measure_tasks", "expand", "execute",
           "resolve_sizes"]

COMPAT = ".".join(__version__.split(".")[:2])
"""The part of the rigidpts version that enters every task id (``major.minor``)."""
PACKING_SCHEMA = 1
"""Bump when packing tasks change what they produce."""


@dataclass(frozen=True)
class Task:
    """One unit of work. ``kind`` is ``"packing"`` or a measurement name; ``depends`` is the
    id of the packing task a measurement needs."""

    id: str
    kind: str
    inputs: dict[str, Any]
    depends: str | None = None

    @property
    def label(self) -> str:
        """Short human-readable description."""
        i = self.inputs
        if self.kind == "packing":
            how = f"mu={i['friction']:g}" if "friction" in i else i["protocol"]
            return f"packing N={i['n']} seed={i['seed']} {how}"
        state = (f"mu={i['friction']:g} P={i['pressure']:g}" if "pressure" in i
                 else f"dphi={i['dphi']:g}")
        return f"{self.kind} N={i['n']} seed={i['seed']} {state} centre {i['center_index']}"


@dataclass
class TaskResult:
    """What a task returns: rows for the store, and packings (packing tasks only)."""

    task_id: str
    kind: str
    rows: list[dict[str, Any]]
    seconds: float
    packings: list[Any] | None = field(default=None, repr=False)


def canonical_json(obj: Any) -> str:
    """Sorted keys, no whitespace, floats by ``repr`` (NaN and inf are rejected).

    Examples
    --------
    >>> canonical_json({"b": [0.1, 2], "a": "x"})
    '{"a":"x","b":[0.1,2]}'
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def task_id(inputs: dict[str, Any]) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of ``inputs`` and :data:`COMPAT`.

    Examples
    --------
    >>> a = task_id({"kind": "packing", "n": 30, "seed": 1})
    >>> a == task_id({"seed": 1, "n": 30, "kind": "packing"}), len(a)
    (True, 16)
    """
    text = canonical_json({"compat": COMPAT, "inputs": inputs})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def center_fractions(center_seed: int, n: int, seed: int, count: int,
                     dim: int = 2) -> list[list[float]]:
    """Centres in box units: the box centre first, then uniform random ones (``dim``
    coordinates each).

    The random ones come from ``numpy.random.default_rng([center_seed, n, seed])`` drawn in
    order, so raising ``count`` keeps the earlier centres (and their task ids).

    Examples
    --------
    >>> c3 = center_fractions(0, 30, 1, 3)
    >>> c3[0], c3[:2] == center_fractions(0, 30, 1, 2)
    ([0.5, 0.5], True)
    """
    import numpy as np

    rng = np.random.default_rng([center_seed, n, seed])
    rest = rng.random((max(count - 1, 0), dim))
    return [[0.5] * dim] + [[float(u) for u in row] for row in rest]


def packing_tasks(spec: StudySpec) -> list[Task]:
    """One trajectory per (N, seed), seed-major: a run stopped early (``max_seconds``)
    holds the first seeds of every N, a balanced smaller ensemble."""
    if spec.frictional:
        return _frictional_packing_tasks(spec)
    out = []
    # task inputs keep their first keys (ellipse_aspect: the grain's), so the ids of stores
    # written before the renaming are the ids of the same tasks now; a square box adds none
    shapes = [{}] if spec.grain_aspect is None else \
        [{"ellipse_aspect": a} for a in spec.grain_aspect]
    box = {} if spec.box_aspect == 1.0 else {"box_aspect": spec.box_aspect}
    # a study that does not name its phi_J search runs the bisection, and its tasks carry
    # no "search": their ids (and results) are those of every store written before
    search = {} if spec.search is None else {"search": spec.search}
    for seed in spec.seeds:
        for n in spec.n:
            for shape in shapes:
                for protocol in spec.protocols:
                    inputs = {"kind": "packing", "schema": PACKING_SCHEMA, "n": n,
                              "seed": seed, "large_fraction": spec.large_fraction,
                              "size_ratio": spec.size_ratio, "dphis": list(spec.dphi),
                              "tol": spec.tol, "jamming_tol": spec.jamming_tol,
                              "protocol": protocol, "format": spec.format,
                              # 2D disk tasks carry no dim: their ids are those they had
                              **({} if spec.dim == 2 else {"dim": spec.dim}), **shape, **box,
                              **search}
                    out.append(Task(task_id(inputs), "packing", inputs))
    return out


def _frictional_packing_tasks(spec: StudySpec) -> list[Task]:
    """One LAMMPS trajectory per (N, seed, mu), seed-major; its frames are the pressures.
    The contact law and protocol (:class:`~rigidpts.generate.lammps.LammpsSettings`, the
    defaults) enter the ids."""
    from dataclasses import asdict

    from rigidpts.generate.lammps import LammpsSettings

    settings = asdict(LammpsSettings())
    out = []
    for seed in spec.seeds:
        for n in spec.n:
            for mu in spec.friction or ():
                inputs = {"kind": "packing", "schema": PACKING_SCHEMA, "engine": "lammps",
                          "n": n, "seed": seed, "large_fraction": spec.large_fraction,
                          "size_ratio": spec.size_ratio, "friction": mu,
                          "pressures": list(spec.pressure), "lammps": settings,
                          "format": spec.format}
                out.append(Task(task_id(inputs), "packing", inputs))
    return out


def measure_tasks(spec: StudySpec, packing: Task) -> list[Task]:
    """Every measurement task that runs on the trajectory of ``packing``."""
    from rigidpts.study.measurements import MEASUREMENTS

    n, seed = packing.inputs["n"], packing.inputs["seed"]
    mu = packing.inputs.get("friction")
    out = []
    for m in spec.measurements:
        if n not in m.n or (mu is not None and mu not in m.friction):
            continue
        centers = center_fractions(spec.center_seed, n, seed, m.centers, spec.dim)
        for bias in m.biases:
            # a flat task's params carry no "bias": its id is the one it had before biases
            params = m.params if bias == "flat" else {**m.params, "bias": bias}
            for d in m.states:
                # a frictional state is (mu, P); a frictionless one its dphi
                state = {"dphi": d} if mu is None else {"friction": mu, "pressure": d}
                for k, c in enumerate(centers):
                    inputs = {"kind": "measure", "measurement": m.name,
                              "schema": MEASUREMENTS[m.name].schema, "packing": packing.id,
                              "n": n, "seed": seed, "large_fraction": spec.large_fraction,
                              **state, "frame": spec.states.index(d), "center_index": k,
                              "center": c,
                              "sizes": (m.sizes if isinstance(m.sizes, str | dict)
                                        else list(m.sizes)),
                              "params": params}
                    out.append(Task(task_id(inputs), m.name, inputs, packing.id))
    return out


def expand(spec: StudySpec) -> tuple[list[Task], list[Task]]:
    """All packing tasks and all measurement tasks of a study.

    Examples
    --------
    >>> from rigidpts.study.spec import parse_spec
    >>> spec = parse_spec({"packings": {"n": [30], "seeds": 2, "dphi": [0.01, 0.1]},
    ...                    "boundaries": {"centers": 3}, "measure": {"nullity": {}}})
    >>> packs, meas = expand(spec)
    >>> len(packs), len(meas)          # 2 seeds; 2 seeds x 2 dphi x 3 centres
    (2, 12)
    """
    packs = packing_tasks(spec)
    return packs, [t for p in packs for t in measure_tasks(spec, p)]


def resolve_sizes(sizes: str | dict[str, float] | list[float], box: Any
                  ) -> list[float] | str:
    """``"all"``: every integer size below ``min(L)``, then the whole system ``max(L)``;
    ``{"step": h}``: every multiple of ``h`` below ``min(L)``, then ``max(L)``;
    ``"events"`` stays ``"events"`` (a nullity sweep over the entry sizes).

    Examples
    --------
    >>> resolve_sizes("all", [4.5, 4.5]), resolve_sizes([2, 3], [4.5, 4.5])
    ([1.0, 2.0, 3.0, 4.0, 4.5], [2.0, 3.0])
    >>> resolve_sizes({"step": 1.5}, [4.5, 4.5])
    [1.5, 3.0, 4.5]
    >>> resolve_sizes("events", [4.5, 4.5])   # the sweep finds the entry sizes itself
    'events'
    """
    from rigidpts.region import grid_sizes

    if sizes == "events":
        return "events"
    if sizes == "all":
        return grid_sizes(box).tolist()
    if isinstance(sizes, dict):
        return grid_sizes(box, float(sizes["step"])).tolist()
    return [float(s) for s in sizes]


def _packing_rows(task: Task, traj: Any) -> list[dict[str, Any]]:
    from rigidpts.network import ContactNetwork

    inp = task.inputs
    jam = traj.jamming
    rows = []
    for frame, (p, res) in enumerate(zip(traj.packings, traj.results, strict=True)):
        net = ContactNetwork.from_packing(p)
        rows.append({
            "task_id": task.id, "packing_id": task.id, "n": inp["n"], "seed": inp["seed"],
            "large_fraction": inp["large_fraction"], "dphi": float(p.metadata["dphi"]),
            "frame": frame, "phi_J": traj.phi_J,
            "phi_J_error": 0.5 * (jam.phi_hi - jam.phi_lo), "phi": p.phi,
            "pressure": net.pressure, "z": net.z, "z_iso": net.z_iso,
            "dz": net.z - net.z_iso, "n_contacts": net.n_contacts,
            "rattlers": int(net.rattler.sum()), "residual": res.residual,
            "converged": bool(res.converged), "jammed": bool(p.metadata["jammed"]),
            "fire_steps": int(res.steps), "box_x": float(p.box[0]), "box_y": float(p.box[1]),
            "file": f"packings/{task.id}.{inp['format']}", "method": f"fire/{inp['protocol']}",
            "seconds": float(res.seconds), "jamming_seconds": float(jam.seconds),
            "error": float(res.residual), "rigidpts_version": __version__,
            "friction": 0.0, "pressure_target": float("nan")})
    return rows


def _frictional_packing_rows(task: Task, packings: list[Any]) -> list[dict[str, Any]]:
    """The packing table's rows of a LAMMPS trajectory: no phi_J (so no dphi), the steps
    and seconds of LAMMPS, the residual of the (polished) forces."""
    from rigidpts.network import ContactNetwork

    inp = task.inputs
    nan = float("nan")
    rows = []
    for frame, p in enumerate(packings):
        net = ContactNetwork.from_packing(p)
        m = p.metadata
        rows.append({
            "task_id": task.id, "packing_id": task.id, "n": inp["n"], "seed": inp["seed"],
            "large_fraction": inp["large_fraction"], "dphi": nan, "frame": frame,
            "phi_J": nan, "phi_J_error": nan, "phi": p.phi, "pressure": net.pressure,
            "z": net.z, "z_iso": net.z_iso, "dz": net.z - net.z_iso,
            "n_contacts": net.n_contacts, "rattlers": int(net.rattler.sum()),
            "residual": net.residual, "converged": True, "jammed": net.n_contacts > 0,
            "fire_steps": int(m["steps"]), "box_x": float(p.box[0]), "box_y": float(p.box[1]),
            "file": f"packings/{task.id}.{inp['format']}", "method": "lammps",
            "seconds": float(m["seconds"]), "jamming_seconds": nan,
            "error": float(net.residual), "rigidpts_version": __version__,
            "friction": float(inp["friction"]), "pressure_target": float(m["pressure_target"])})
    return rows


def _run_frictional_packing(task: Task) -> TaskResult:
    """Every pressure of the trajectory by LAMMPS, each from the seed's random start."""
    from rigidpts.generate.lammps import LammpsSettings, generate_frictional
    from rigidpts.packing import Packing

    t0 = time.perf_counter()
    inp = task.inputs
    settings = LammpsSettings(**inp["lammps"])
    packings = []
    for P in inp["pressures"]:
        p = generate_frictional(inp["n"], inp["friction"], P, seed=inp["seed"],
                                large_fraction=inp["large_fraction"],
                                size_ratio=inp["size_ratio"], settings=settings)
        # the contact forces are the packing's own (LAMMPS's): keep them with the id
        packings.append(Packing(p.positions, p.radii, p.box, p.k,
                                {**p.metadata, "packing_id": task.id},
                                grain_model=p.grain_model, contact_forces=p.contact_forces))
    return TaskResult(task.id, task.kind, _frictional_packing_rows(task, packings),
                      time.perf_counter() - t0, packings)


def _run_packing(task: Task) -> TaskResult:
    from rigidpts.generate.jamming import generate_trajectory

    if task.inputs.get("engine") == "lammps":
        return _run_frictional_packing(task)
    t0 = time.perf_counter()
    inp = task.inputs
    traj = generate_trajectory(inp["n"], inp["dphis"], inp["seed"], inp["large_fraction"],
                               dim=inp.get("dim", 2),
                               tol=inp["tol"], size_ratio=inp["size_ratio"],
                               jamming_tol=inp["jamming_tol"], protocol=inp["protocol"],
                               grain_aspect=inp.get("ellipse_aspect"),
                               box_aspect=inp.get("box_aspect"),
                               search=inp.get("search", "bisection"))
    packings = [p.with_positions(p.positions, packing_id=task.id) for p in traj.packings]
    return TaskResult(task.id, task.kind, _packing_rows(task, traj),
                      time.perf_counter() - t0, packings)


def _run_measure(task: Task, packing: Any) -> TaskResult:
    import numpy as np

    from rigidpts.network import ContactNetwork
    from rigidpts.study.measurements import MEASUREMENTS, resolve

    t0 = time.perf_counter()
    inp = task.inputs
    net = ContactNetwork.from_packing(packing)
    box = packing.box
    center = np.asarray(inp["center"]) * box
    sizes = resolve_sizes(inp["sizes"], box)
    fn = resolve(MEASUREMENTS[task.kind].target)
    # a state that unjammed (every grain a rattler) has no force network: no rows
    rows = fn(net, sizes, center, inp["params"], int(task.id[:8], 16)) \
        if net.n_contacts else []
    seconds = time.perf_counter() - t0
    common = {"task_id": task.id, "packing_id": inp["packing"], "measurement": task.kind,
              "n": inp["n"], "seed": inp["seed"], "large_fraction": inp["large_fraction"],
              "dphi": inp.get("dphi", float("nan")), "frame": inp["frame"],
              "phi": packing.phi,
              "pressure": net.pressure, "z": net.z, "dz": net.z - net.z_iso,
              "box_max": float(box.max()), "center_index": inp["center_index"],
              "center_x": float(center[0]), "center_y": float(center[1]),
              "task_seconds": seconds, "rigidpts_version": __version__,
              "friction": float(inp.get("friction", 0.0)),
              "pressure_target": float(inp.get("pressure", float("nan")))}
    return TaskResult(task.id, task.kind, [common | r for r in rows], seconds)


def execute(task: Task, packing: Any = None) -> TaskResult:
    """Run one task (in a worker); a measurement needs its packing (one frame).

    This is the function the back-ends ship to workers: it imports what it needs, touches
    no file, and its result depends only on ``task.inputs``.
    """
    if task.kind == "packing":
        return _run_packing(task)
    if packing is None:
        raise ValueError(f"task {task.id} ({task.kind}) needs its packing")
    return _run_measure(task, packing)
