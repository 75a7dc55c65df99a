"""The generator: FIRE energy minimisation (numba) and jammed packings at a chosen dphi.

Disks (``dim=2``, the default) and spheres (``dim=3``) through one code path: ``dim`` is
an argument of the entry points that create a packing (:func:`random_packing`,
:func:`find_jamming`, :func:`generate_trajectory`, :func:`generate_packing`); everything
downstream reads it from the data. In 3D the mixture defaults to half large grains
(diameter ratio 1.4, O'Hern et al. 2003); the 2D defaults are unchanged.

It sits above :mod:`rigidpts.network` (the Newton polish of :mod:`~rigidpts.generate.fire`
uses the contact network), so :mod:`rigidpts.packing` stays the model and its files.

- :mod:`rigidpts.generate.starts`: the mixture per dimension and the random starts;
- :mod:`rigidpts.generate.result`: :class:`MinimizeResult`, the outcome of the minimiser;
- :mod:`rigidpts.generate.fire`: one FIRE 2.0 for every grain kind, over generalised
  coordinates (positions, and an ellipse's angle) with cell/Verlet lists, the sparse Newton
  polish; the grain kind's part is chosen in one place, ``fire._grain_hooks``
  (:mod:`rigidpts.generate.ellipse` holds the ellipses' energy and Newton Hessian);
- :mod:`rigidpts.generate.jamming`: random starts, phi_J bisection (and the decompression
  protocol's own jamming point, :func:`refind_jamming`), dphi trajectories;
- :mod:`rigidpts.generate.protocols`: the per-dphi report of both protocols (spread of P,
  unjammed states).
"""

from rigidpts.generate.fire import energy_and_forces, minimize
from rigidpts.generate.jamming import (
    JammingResult,
    Trajectory,
    find_jamming,
    generate_packing,
    generate_trajectory,
    random_packing,
    refind_jamming,
)
from rigidpts.generate.protocols import protocol_report
from rigidpts.generate.result import MinimizeResult

__all__ = [
    "MinimizeResult",
    "energy_and_forces",
    "minimize",
    "JammingResult",
    "Trajectory",
    "find_jamming",
    "generate_packing",
    "generate_trajectory",
    "random_packing",
    "protocol_report",
    "refind_jamming",
]
