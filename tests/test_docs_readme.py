"""What the README says of the main job's numbers holds for the main job's packing."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module")
def main_job_network():
    from rigidpts.cli.run import TOL
    from rigidpts.generate.jamming import generate_trajectory
    from rigidpts.network import ContactNetwork

    traj = generate_trajectory(300, [0.01], 1, 1 / 3, tol=TOL)  # `rigidpts run`'s defaults
    return ContactNetwork.from_packing(traj.packings[0])


def test_isostatic_term_is_equations_minus_fixed_forces_of_the_clusters(main_job_network):
    from rigidpts.analysis import RegionAnalysis

    text = " ".join(README.read_text().split())
    size, iso, n_iso = map(int, re.search(
        r"size (\d+) of the main job: `isostatic = (\d+)`, `n_isostatic = (\d+)`",
        text).groups())
    net = main_job_network
    a = RegionAnalysis(net, float(size), net.packing.box / 2)
    clusters = a.isostatic_clusters
    assert (a.terms["isostatic"], len(clusters)) == (iso, n_iso)
    # the README's definition: 2|G| - |D| summed over the clusters, not their number
    d = net.packing.dim
    assert a.terms["isostatic"] == sum(d * len(c.grains) - len(c.contacts) for c in clusters)
    assert a.terms["isostatic"] != len(clusters)
