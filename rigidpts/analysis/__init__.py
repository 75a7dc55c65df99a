"""Why the true nullity departs from counting: local determination (red), isostatic
clusters (yellow), underdetermined clusters (green), stressed blocks and wheel moves.

The algorithms are plain functions in the submodules; :class:`RegionAnalysis` is the thin
object that runs them lazily for one region and checks the accounting identity

    dn - dn_nom = dn_local + dn_iso + 3 k + dn_glue + dn_special.

See ``docs/clusters.md``.
"""

from rigidpts.analysis.accounting import CONTACT_CLASSES, STEPS, RegionAnalysis
from rigidpts.analysis.clusters import (
    Cluster,
    StressedBlock,
    contacts_wrap,
    green_clusters,
    isostatic_clusters,
    stressed_blocks,
)
from rigidpts.analysis.determination import (
    DeterminedSet,
    LocalDetermination,
    determined_set,
    local_determination,
)
from rigidpts.analysis.matroid import actual_rank, generic_rank
from rigidpts.analysis.sweep import TermsSweep, sweep_terms

__all__ = [
    "RegionAnalysis",
    "CONTACT_CLASSES",
    "STEPS",
    "Cluster",
    "StressedBlock",
    "LocalDetermination",
    "DeterminedSet",
    "local_determination",
    "determined_set",
    "isostatic_clusters",
    "green_clusters",
    "stressed_blocks",
    "contacts_wrap",
    "generic_rank",
    "actual_rank",
    "TermsSweep",
    "sweep_terms",
]
