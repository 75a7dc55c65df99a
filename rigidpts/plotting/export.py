"""Per-grain classes of a region as a GSD file, for OVITO and other HOOMD tools.

:func:`save_gsd_classes` writes one HOOMD GSD frame: the packing exactly as
:func:`rigidpts.packing.io_gsd.save_gsd_packing` writes it (2D or 3D, box-centred float32
positions, ``diameter = 2 R``, the lossless float64 ``log/rigidpts/*`` state), except that
``particles.types`` / ``particles.typeid`` are the grain classes of the region instead of
the size types ``A`` / ``B``:

=======  ================  ==========================================================
typeid   type name         grain
=======  ================  ==========================================================
0        ``outside``       not a constraint grain of the region (grey in pictures)
1        ``rattler``       a rattler (white), left out of every count
2        ``local``         consumed by local determination (red)
3        ``isostatic``     all variable contacts determined, not consumed (yellow)
4        ``undetermined``  some variable contact undetermined (green)
=======  ================  ==========================================================

The names are :data:`GRAIN_TYPES`; classes 2-4 are
:attr:`RegionAnalysis.grain_class <rigidpts.analysis.RegionAnalysis.grain_class>` plus 2.
Every type is listed in every file, present or not, so a typeid means the same in all of
them. OVITO colours particles by type and reads ``log/particles/*`` chunks as particle
properties; two are written:

- ``log/particles/rigidpts_boundary`` (uint8): 1 for a boundary grain (a constraint grain
  that is not interior, dashed in pictures), else 0;
- ``log/particles/rigidpts_cluster`` (int32): the index of the grain's isostatic cluster
  (type ``isostatic``) or underdetermined cluster (type ``undetermined``), largest first as
  in :mod:`rigidpts.analysis.clusters`; -1 for every other grain.

The region itself is in ``log/rigidpts_region/size`` and ``log/rigidpts_region/center``.
The file is still a rigidpts packing file: :func:`rigidpts.packing.io.load_packing` reads
the packing back bit for bit (the size types are then lost; the radii are not).

This module sits in :mod:`rigidpts.plotting`, not :mod:`rigidpts.packing`: it needs
:mod:`rigidpts.analysis` (for the classes), which the file layer must not import.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import gsd.hoomd
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigidpts.errors import ParameterError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.packing._io_common import atomic_write
from rigidpts.packing.io_gsd import _frame
from rigidpts.plotting.packing import _region_of

if TYPE_CHECKING:
    from rigidpts.analysis import RegionAnalysis

__all__ = ["GRAIN_TYPES", "grain_types", "save_gsd_classes"]

GRAIN_TYPES = ("outside", "rattler", "local", "isostatic", "undetermined")
"""The GSD type names, in typeid order."""


def grain_types(network: ContactNetwork, analysis: RegionAnalysis) -> NDArray[np.int64]:
    """Per grain of the packing: its index in :data:`GRAIN_TYPES`.

    Examples
    --------
    >>> from rigidpts.analysis import RegionAnalysis
    >>> net = overlapping_network(70, 7, seed=3)
    >>> a = RegionAnalysis(net, 4.0, (3.5, 3.5))
    >>> dict(zip(GRAIN_TYPES, np.bincount(grain_types(net, a), minlength=5).tolist()))
    {'outside': 23, 'rattler': 1, 'local': 16, 'isostatic': 3, 'undetermined': 27}
    """
    if analysis.network is not network:
        raise RegionError("the analysis belongs to another contact network")
    out = np.zeros(network.packing.n, dtype=np.int64)
    out[network.rattler] = 1
    out[analysis.region.grains] = 2 + analysis.grain_class
    return out


def save_gsd_classes(path: str | os.PathLike[str], network: ContactNetwork,
                     size: float | None = None, center: ArrayLike | None = None,
                     analysis: RegionAnalysis | None = None) -> None:
    """Write the packing and the class of every grain in the region as one GSD frame.

    Parameters
    ----------
    path : path
        The ``.gsd`` file (written atomically: replaced only once complete).
    network : ContactNetwork
        A 2D or 3D contact network.
    size, center : float, sequence of float
        The region (square or cube of side ``size``). Both default to those of ``analysis``
        (and must agree with it if given too); ``center`` otherwise to the box centre.
    analysis : RegionAnalysis, optional
        Reuse an analysis of the region (else one is made).

    Raises
    ------
    ParameterError
        ``path`` does not end in ``.gsd``.
    RegionError
        No size and no analysis, a region that cannot be built, or an analysis of another
        network or region.

    Examples
    --------
    >>> import os, tempfile
    >>> import gsd.hoomd
    >>> from rigidpts.analysis import RegionAnalysis
    >>> net = overlapping_network(70, 7, seed=3)
    >>> a = RegionAnalysis(net, 4.0, (3.5, 3.5))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_gsd_classes(os.path.join(d, "c.gsd"), net, analysis=a)
    ...     with gsd.hoomd.open(os.path.join(d, "c.gsd")) as t:
    ...         f = t[0]
    >>> f.particles.types
    ['outside', 'rattler', 'local', 'isostatic', 'undetermined']
    >>> np.array_equal(f.particles.typeid, grain_types(net, a))
    True
    >>> int(f.log["particles/rigidpts_boundary"].sum()), f.log["rigidpts_region/size"].tolist()
    (22, [4.0])
    """
    if Path(os.fspath(path)).suffix.lower() != ".gsd":
        raise ParameterError(f"{os.fspath(path)}: the class export is a GSD file; the name"
                             " must end in .gsd")
    size, center = _region_of(network, size, center, analysis)
    if size is None:
        raise RegionError("the class export needs a size R (or an analysis)")
    if analysis is None:
        from rigidpts.analysis import RegionAnalysis

        analysis = RegionAnalysis(network, size, center)
    types = grain_types(network, analysis)
    region = analysis.region
    boundary = np.zeros(network.packing.n, dtype=np.uint8)
    boundary[region.boundary_grains] = 1
    cluster = np.full(network.packing.n, -1, dtype=np.int32)
    cluster[region.grains] = analysis.grain_cluster  # -1 for local grains

    frame = _frame(network.packing, 0)
    frame.particles.types = list(GRAIN_TYPES)
    frame.particles.typeid = types.astype(np.uint32)
    frame.log = {
        **frame.log,
        "particles/rigidpts_boundary": boundary,
        "particles/rigidpts_cluster": cluster,
        "rigidpts_region/size": np.array([float(analysis.size)], dtype=np.float64),
        "rigidpts_region/center": np.asarray(analysis.center, dtype=np.float64),
    }

    def write(tmp: Path) -> None:
        with gsd.hoomd.open(os.fspath(tmp), mode="w") as traj:
            traj.append(frame)

    atomic_write(path, write)
