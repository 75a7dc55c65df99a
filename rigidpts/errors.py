"""The exceptions rigidpts raises.

Every error a user can provoke with bad input is a subclass of :class:`RigidptsError`,
so a script can catch them all at once; the subclasses say what went wrong.

- :class:`InvalidPackingError` (also a ``ValueError``): positions, radii or box that do not
  describe a valid periodic disk packing (NaN/inf, wrong shape or dtype, non-positive radii or
  box, fewer than two grains, coincident centres, a box too small for minimum-image contacts).
- :class:`PackingFormatError` (also a ``ValueError``): a file that is not a packing file
  rigidpts can read (unknown extension, missing keys, unknown ``format_version``, a corrupted
  file, metadata that cannot be stored, a frame out of range, or several frames where one
  was asked for without ``frame=``).
- :class:`RegionError` (also a ``ValueError``): a boundary that cannot be built (size <= 0,
  non-finite centre, an empty region, ``min(L) <= R < max(L)``). Its subclass
  :class:`UnboundedEnsembleError`: a region (wrapped around the periodic box) whose force
  network ensemble is unbounded, so that it cannot be sampled and ``C(R)`` is undefined.
  Its subclass :class:`AllRattlersError`: a packing in which every grain is a rattler (fewer
  than ``d + 1`` contacts, removed recursively), so that it has no contact network and no
  region, size or centre can be analysed (e.g. a packing below jamming).
- :class:`ParameterError` (also a ``ValueError``): an argument outside its documented domain
  (a negative or zero budget, a count below one, an unknown method name, an output path that
  cannot be written), refused before any work starts.
- :class:`StudyError` (also a ``ValueError``): a study file or store that cannot be used (an
  invalid study specification, or a store that holds a different study).
- :class:`ConvergenceError` (also a ``RuntimeError``): a minimiser or bisection that did not
  reach its tolerance within its budget.
- :class:`ConsistencyError` (also a ``RuntimeError``): an internal check of the physics failed,
  e.g. ``A(R) f0(R) = b(R)`` does not hold to the packing's residual.
- :class:`MissingDependencyError` (also an ``ImportError``): an optional dependency is not
  installed (e.g. LAMMPS for frictional packings); the message names the extra to install.

A file that does not exist raises Python's own :class:`FileNotFoundError` (an ``OSError``).

Warnings: reading a GSD frame without rigidpts' float64 chunks warns
:class:`rigidpts.packing.PrecisionWarning` (a ``UserWarning``): the float32 state is used;
reading a packing whose force-balance residual exceeds
:data:`rigidpts.packing.io.FORCE_BALANCE_TOL` (1e-6) warns
:class:`rigidpts.packing.ForceBalanceWarning` (a ``UserWarning``): relax it with
``rigidpts minimize FILE -o OUT`` (:func:`rigidpts.generate.minimize`);
a sampler run allowed (``force=True``) past its estimated set-up cost warns
:class:`rigidpts.sampling.BudgetWarning` (a ``RuntimeWarning``); a correlation sweep
(:func:`rigidpts.sampling.correlate`) whose ``q0`` or regions are still not reliable at the
end of their budget warns :class:`rigidpts.sampling.ReliabilityWarning` (a ``UserWarning``).

Messages show the user's values as typed (:func:`show`): ``nan``, ``-0.5``, ``[1, 2]``, never
``np.float64(-0.5)``.

Renamed parameters (:func:`renamed`): a keyword, CLI flag or study key that was renamed keeps
its old name as an alias; giving both names with different values raises
:class:`ParameterError` (or the error type of the caller, e.g. :class:`StudyError` for a study
file).
"""

from __future__ import annotations

import numbers
from typing import Any

__all__ = [
    "RigidptsError",
    "InvalidPackingError",
    "PackingFormatError",
    "RegionError",
    "UnboundedEnsembleError",
    "AllRattlersError",
    "ParameterError",
    "StudyError",
    "ConvergenceError",
    "ConsistencyError",
    "MissingDependencyError",
    "renamed",
    "show",
]


class RigidptsError(Exception):
    """Base class of every error raised by rigidpts."""


class InvalidPackingError(RigidptsError, ValueError):
    """Positions, radii or box do not describe a valid periodic packing."""


class PackingFormatError(RigidptsError, ValueError):
    """A file is not a packing file that rigidpts can read."""


class RegionError(RigidptsError, ValueError):
    """A boundary (size, centre) cannot be built on this packing."""


class UnboundedEnsembleError(RegionError):
    """The region's force network ensemble ``{f >= 0 : A f = b}`` is unbounded, so ``C(R)``
    is not defined: a region wrapped around the periodic box (not the whole system) can
    carry compressive self-stresses round the torus."""


class AllRattlersError(RegionError):
    """Every grain of the packing is a rattler: there is no contact network, so no region
    (whatever its size or centre) holds anything to analyse."""


class ParameterError(RigidptsError, ValueError):
    """An argument is outside its documented domain (checked before any work starts)."""


class StudyError(RigidptsError, ValueError):
    """A study specification or store cannot be used as asked."""


class ConvergenceError(RigidptsError, RuntimeError):
    """An iterative method did not reach its tolerance within its budget."""


class ConsistencyError(RigidptsError, RuntimeError):
    """An internal physics check failed (e.g. A f0 != b beyond the residual)."""


class MissingDependencyError(RigidptsError, ImportError):
    """An optional dependency is not installed; the message says which extra installs it."""


def show(value: Any) -> str:
    """A value for an error message, as a user would type it: numbers plain (``nan``,
    ``-0.5``, never ``np.float64(-0.5)``), strings quoted, sequences element by element.

    Examples
    --------
    >>> import numpy as np
    >>> show(np.float64(-0.5)), show(float("nan")), show(np.array([1.0, 2.5])), show("x")
    ('-0.5', 'nan', '[1, 2.5]', "'x'")
    """
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):g}"
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy arrays and scalars
        return show(value.tolist())
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return repr(value)


def renamed(name: str, value: Any, alias: str, alias_value: Any, *,
            error: type[RigidptsError] = ParameterError) -> Any:
    """The value of a renamed parameter given as ``name`` or as its older alias ``alias``.

    None means *not given*: the value given under either name (None if neither). Both
    given with equal values is that value; both given with different values raises
    ``error`` naming both. Every renamed keyword, flag and study key goes through here,
    so they all behave alike.

    Parameters
    ----------
    name, value : str, object
        The current name (as the user would write it: ``"grain_aspect"``,
        ``"--grain-aspect"``, ``"packings.grain_aspect"``) and the value given under it.
    alias, alias_value : str, object
        The old name and the value given under it.
    error : type, optional
        The exception raised on a conflict (default :class:`ParameterError`).

    Returns
    -------
    object
        The one value given, or None.

    Raises
    ------
    ParameterError
        (or ``error``) Both names given with different values.

    Examples
    --------
    >>> renamed("grain_aspect", None, "ellipse_aspect", 1.5)
    1.5
    >>> renamed("grain_aspect", 1.5, "ellipse_aspect", 1.5), renamed("x", None, "y", None)
    (1.5, None)
    >>> renamed("grain_aspect", 2.0, "ellipse_aspect", 1.5)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: grain_aspect=2 and its alias ellipse_aspect=1.5 disagree: ...
    """
    if alias_value is None:
        return value
    if value is None:
        return alias_value
    try:
        same = value is alias_value or bool(value == alias_value)
    except (TypeError, ValueError):  # e.g. arrays, whose == is elementwise: not the same
        same = False
    if same:
        return value
    raise error(f"{name}={show(value)} and its alias {alias}={show(alias_value)} disagree:"
                " give one of them")
