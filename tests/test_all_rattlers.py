"""A packing in which every grain is a rattler has no contact network: every region,
sweep and system builder, and every command that analyses regions, refuses it with that
cause (:class:`~rigidpts.errors.AllRattlersError`, exit code 2), not as an empty region at
some size or an empty table."""

from __future__ import annotations

import numpy as np
import pytest

from rigidpts.cli.main import main
from rigidpts.errors import AllRattlersError, RegionError
from rigidpts.network import ContactNetwork
from rigidpts.nullity import sweep_nullity
from rigidpts.packing import Packing, save_packing
from rigidpts.region import Boundary, Region, require_network
from rigidpts.system import build_system


def dilute_lattice(side: int = 6, spacing: float = 1.5) -> Packing:
    """``side**2`` unit disks on a square lattice of spacing 1.5: no two touch
    (phi = pi/4 / 1.5^2 = 0.35, far below jamming)."""
    g = (np.arange(side) + 0.5) * spacing
    pos = np.array([(x, y) for x in g for y in g])
    return Packing(pos, np.full(len(pos), 0.5), [side * spacing] * 2)


def touching_chains(side: int = 6) -> Packing:
    """Rows of touching disks (overlap 0.1) with gaps between rows: every grain has two
    contacts, fewer than the three a 2D non-rattler needs, so all are rattlers although
    there are contacts."""
    pos = np.array([(0.45 + 0.9 * i, 0.75 + 1.5 * r) for r in range(side) for i in range(10)])
    return Packing(pos, np.full(len(pos), 0.5), [9.0, 1.5 * side])


@pytest.mark.parametrize("make", [dilute_lattice, touching_chains])
def test_every_builder_refuses_an_all_rattler_packing(make):
    p = make()
    net = ContactNetwork.from_packing(p)
    assert net.n_nonrattlers == 0 and net.rattler.all()
    if make is touching_chains:
        assert net.n_all_contacts == p.n  # contacts exist; recursion removes them all
    centre = p.box / 2
    calls = [lambda: sweep_nullity(net, [2.0, 3.0], centre),
             lambda: sweep_nullity(net, "events", centre),
             lambda: sweep_nullity(net, centers=2),
             lambda: sweep_nullity(net, [float(p.box.max())], centre, "numeric"),
             lambda: Region(net, Boundary(3.0, tuple(centre))),
             lambda: build_system(net, float(p.box.max()), centre),
             lambda: require_network(net)]
    for call in calls:
        with pytest.raises(AllRattlersError, match=rf"every grain is a rattler \({p.n} grains,"
                           r" 0 with at least 3 contacts\)"):
            call()
    assert issubclass(AllRattlersError, RegionError)


def test_one_rigid_grain_is_enough():
    """The check is exactly 'no non-rattler': add one cluster of four mutually touching
    disks (a triangle of side 0.9 and its centroid: three contacts each) to the dilute
    lattice and the whole-system sweep runs."""
    lattice = dilute_lattice()
    tri = np.array([[4.55, 4.5], [5.45, 4.5], [5.0, 4.5 + 0.45 * np.sqrt(3)]])
    tri = np.vstack([tri, tri.mean(axis=0)])
    keep = np.linalg.norm((lattice.positions[:, None] - tri[None]), axis=2).min(axis=1) > 1.2
    p = Packing(np.vstack([lattice.positions[keep], tri]), np.full(keep.sum() + 4, 0.5),
                lattice.box)
    net = ContactNetwork.from_packing(p)
    assert net.n_nonrattlers == 4
    assert require_network(net) is net
    sweep = sweep_nullity(net, [float(p.box.max())], p.box / 2)
    assert sweep.records[-1].n_interior == 4


COMMANDS = ["nullity {f}", "nullity {f} --sizes events", "clusters {f} --size 4",
            "draw {f} --size 4 -o {tmp}/d.png", "sample {f} --size 4 --steps 50",
            "correlate {f} --steps 50", "correlate {f} --sizes 4 --no-q0 --steps 50"]


@pytest.mark.parametrize("argv", COMMANDS)
def test_commands_refuse_with_the_cause(tmp_path, capsys, argv):
    f = tmp_path / "dilute.npz"
    save_packing(f, dilute_lattice())
    code = main(argv.format(f=f, tmp=tmp_path).split())
    captured = capsys.readouterr()
    assert code == 2
    line = captured.err.strip().splitlines()[-1]
    assert line.startswith("rigidpts: AllRattlersError: every grain is a rattler (36 grains")
    assert "q0" not in captured.out
