"""rigidpts: graph-theoretic rigidity analysis of jammed disk packings.

The pipeline runs one way: a :class:`~rigidpts.packing.Packing` gives a
:class:`~rigidpts.network.ContactNetwork`; a square boundary of size R gives the
force-balance system ``A(R) f = b(R)``; its rank gives the true nullity ``dn(R)`` and the
length scale ``R0``.

The flat script API: ``import rigidpts`` gives every name a script needs,

- packings: :func:`~rigidpts.generate.generate_packing`,
  :func:`~rigidpts.generate.generate_trajectory`, :func:`~rigidpts.packing.load_packing`,
  :func:`~rigidpts.packing.load_packings`, :func:`~rigidpts.packing.save_packing`,
  :func:`~rigidpts.packing.save_packings`, :class:`~rigidpts.packing.Packing`,
  :func:`~rigidpts.generate.minimize` (relax a packing into force balance at fixed box, e.g.
  one from another program that reading warned about:
  :class:`~rigidpts.packing.ForceBalanceWarning`);
- the network and its regions: :class:`~rigidpts.network.ContactNetwork`,
  :func:`~rigidpts.system.build_system`;
- nullity and its terms: :func:`~rigidpts.nullity.sweep_nullity`,
  :class:`~rigidpts.analysis.RegionAnalysis`, :func:`~rigidpts.analysis.sweep_terms`;
- pictures: :func:`~rigidpts.plotting.draw_packing`;
- the force network ensemble: :class:`~rigidpts.sampling.Sampler`,
  :func:`~rigidpts.sampling.correlate`;
- modules: :mod:`rigidpts.data` (example packings) and :mod:`rigidpts.errors`.

Each name is imported from its home module on first use (``__getattr__``), so ``import
rigidpts`` itself loads no scientific library and compiles nothing; numba, matplotlib and
the sampler load only when a name that needs them is touched. Every subpackage
(``rigidpts.nullity``, ``rigidpts.analysis``, ...) is reachable the same way.

Examples
--------
>>> net = overlapping_network(60, 6, seed=4)      # rigidpts.data, in the doctest namespace
>>> sweep = rigidpts.sweep_nullity(net, [2, 3, 4, 5, 6], (3.0, 3.0))
>>> bool(np.all(sweep.nullities >= sweep.nominal_nullities))   # rank A <= 2m
True
>>> rigidpts.sweep_nullity is rigidpts.nullity.sweep_nullity
True
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# The threaded 3D FIRE kernel meets its threads once per step. GNU OpenMP's default
# spin-waiting costs ~7 ms per meeting when another process holds a core (against ~4 us
# passive), so waiting threads sleep unless the user chose otherwise. It must be set before
# numba starts its OpenMP pool, i.e. before any kernel runs: hence here.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# name -> the public module it lives in
_HOMES: dict[str, str] = {
    "generate_packing": "rigidpts.generate",
    "generate_trajectory": "rigidpts.generate",
    "minimize": "rigidpts.generate",
    "load_packing": "rigidpts.packing",
    "load_packings": "rigidpts.packing",
    "save_packing": "rigidpts.packing",
    "save_packings": "rigidpts.packing",
    "Packing": "rigidpts.packing",
    "ContactNetwork": "rigidpts.network",
    "build_system": "rigidpts.system",
    "sweep_nullity": "rigidpts.nullity",
    "RegionAnalysis": "rigidpts.analysis",
    "sweep_terms": "rigidpts.analysis",
    "draw_packing": "rigidpts.plotting",
    "Sampler": "rigidpts.sampling",
    "correlate": "rigidpts.sampling",
}
__all__ = [
    "generate_packing",
    "generate_trajectory",
    "minimize",
    "load_packing",
    "load_packings",
    "save_packing",
    "save_packings",
    "Packing",
    "ContactNetwork",
    "build_system",
    "sweep_nullity",
    "RegionAnalysis",
    "sweep_terms",
    "draw_packing",
    "Sampler",
    "correlate",
    "data",
    "errors",
    "__version__",
]

if TYPE_CHECKING:  # for type checkers and IDEs only; at run time these load lazily
    from rigidpts import data, errors
    from rigidpts.analysis import RegionAnalysis, sweep_terms
    from rigidpts.generate import generate_packing, generate_trajectory, minimize
    from rigidpts.network import ContactNetwork
    from rigidpts.nullity import sweep_nullity
    from rigidpts.packing import (
        Packing,
        load_packing,
        load_packings,
        save_packing,
        save_packings,
    )
    from rigidpts.plotting import draw_packing
    from rigidpts.sampling import Sampler, correlate
    from rigidpts.system import build_system


def __getattr__(name: str) -> Any:
    """Import a flat-API name, or a subpackage, on first access."""
    home = _HOMES.get(name)
    if home is not None:
        value = getattr(importlib.import_module(home), name)
        globals()[name] = value  # later accesses skip this function
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    # the public names only (not the imports this module needs for its lazy loading)
    return sorted(set(__all__) | {k for k in globals() if k.startswith("__")})
