"""Small example packings and networks for documentation, doctests and tutorials.

Plain functions, as ``freud.data.make_random_system``: each one builds a packing (or a
network) whose construction is written out in its docstring, so that an example reads
``net = overlapping_network(60, 6, seed=4)`` instead of four lines of set-up. One module
per kind of grain, every name re-exported here:

- :mod:`rigidpts.data.disks`: 2D disks. Random overlapping packings
  (:func:`overlapping_packing`, :func:`overlapping_network`,
  :func:`overlapping_bidisperse_packing`), a real jammed packing (:func:`jammed_packing`,
  :func:`jammed_network`), the exact triangular crystal and its pieces
  (:func:`triangular_crystal`, :func:`hexagonal_patch`, :func:`glued_wheel`,
  :func:`triangular_torus_bars`), :func:`jittered_lattice` and :func:`k4_packing`.
- :mod:`rigidpts.data.spheres`: 3D spheres. :func:`tetrahedral_cage` (a grain with four
  contacts), the fcc and simple cubic crystals (:func:`fcc_crystal`, :func:`cubic_crystal`)
  and the fcc motifs with their self-stress counts (:func:`fcc_sites`, :func:`motif_bars`,
  :func:`fcc_motif`, :data:`MOTIF_STRESSES`).
- :mod:`rigidpts.data.ellipses`: 2D ellipses. :func:`overlapping_ellipse_packing`,
  :func:`as_ellipses` (disks as circles with the torque model) and the exact
  :func:`ellipse_crystal`.

``__all__`` here is the three modules' ``__all__`` in turn; no name is defined by two of
them (``tests/test_data.py``).

Under pytest every function of :data:`__all__` (disks, spheres and ellipses alike), ``np``,
``rigidpts``, ``Packing`` and ``ContactNetwork`` are in the doctest namespace
(``conftest.py`` at the repository root), so docstrings use them without imports.

Examples
--------
>>> net = overlapping_network(60, 6, seed=4)
>>> net.packing.n, net.n_contacts > 2 * net.n_nonrattlers
(60, True)
>>> fcc_crystal(2).dim, ellipse_crystal().shape
(3, 'ellipse')
"""

from rigidpts.data import disks, ellipses, spheres
from rigidpts.data.disks import *  # noqa: F403  (the names of disks.__all__)
from rigidpts.data.ellipses import *  # noqa: F403
from rigidpts.data.spheres import *  # noqa: F403

__all__: list[str] = []
__all__ += disks.__all__
__all__ += spheres.__all__
__all__ += ellipses.__all__
