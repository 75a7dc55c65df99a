"""Why the true nullity departs from counting: local determination (red), isostatic
clusters (yellow), underdetermined clusters (green), stressed blocks and wheel moves.

The algorithms are plain functions in the submodules; their ranks come from
:mod:`rigidpts.rank`. :class:`RegionAnalysis` is the thin object that runs them lazily for
one region and checks the accounting identity

    dn - dn_nom = dn_local + dn_isostatic + 3 k + dn_glue + dn_special.

See ``docs/clusters.md``. For frictional disks, :func:`rigid_clusters` gives the rigid
cluster decomposition of the (3,3) pebble game (``docs/friction.md``).
"""

from rigidpts.analysis.accounting import CONTACT_CLASSES, STEPS, RegionAnalysis
from rigidpts.analysis.clusters import (
    Cluster,
    StressedBlock,
    contacts_wrap,
    isostatic_clusters,
    stressed_blocks,
    underdetermined_clusters,
)
from rigidpts.analysis.determination import (
    DeterminedSet,
    LocalDetermination,
    determined_set,
    local_determination,
    solve_local,
)
from rigidpts.analysis.rigid_clusters import RigidClusters, rigid_clusters
from rigidpts.analysis.sweep import TermsSweep, sweep_terms

__all__ = [
    "RegionAnalysis",
    "RigidClusters",
    "rigid_clusters",
    "CONTACT_CLASSES",
    "STEPS",
    "Cluster",
    "StressedBlock",
    "LocalDetermination",
    "DeterminedSet",
    "local_determination",
    "solve_local",
    "determined_set",
    "isostatic_clusters",
    "underdetermined_clusters",
    "stressed_blocks",
    "contacts_wrap",
    "TermsSweep",
    "sweep_terms",
]
