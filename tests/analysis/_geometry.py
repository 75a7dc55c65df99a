"""Hand-built configurations with known cluster structure (triangular lattice pieces)."""

from __future__ import annotations

import numpy as np

from rigidpts.network import ContactNetwork
from rigidpts.packing import Packing

A = 0.96875  # compressed lattice spacing (dyadic): neighbours overlap, next ones don't touch
E1 = np.array([A, 0.0])
E2 = np.array([A / 2, A * np.sqrt(3) / 2])
NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, -1), (-1, 1))


def hex_distance(q: int, r: int) -> int:
    return max(abs(q), abs(r), abs(q + r))


def wheel_glued_by_determined_contacts() -> tuple[ContactNetwork, dict]:
    """A hexagonal patch of 19 equal disks (7 wheel stresses, one stressed block), a hinge
    grain H = (2, 1) touching two patch grains, and a complete wheel around (3, 1) that
    contains H. One wheel rim grain, (3, 0), also touches the patch grain (2, 0).

    The three contacts H-(1,1), H-(2,0) and (3,0)-(2,0) are coloops (determined, yellow
    bonds between green grains); the wheel's 12 bonds form their own stressed block, a
    separate green cluster glued to the patch through determined contacts only.
    """
    patch = [(q, r) for q in range(-2, 3) for r in range(-2, 3) if hex_distance(q, r) <= 2]
    wheel_centre = (3, 1)
    wheel = [wheel_centre] + [(3 + dq, 1 + dr) for dq, dr in NEIGHBOURS]
    sites = patch + [s for s in wheel if s not in patch]
    pos = np.array([q * E1 + r * E2 for q, r in sites]) + [5.0, 5.0]
    packing = Packing(pos, np.full(len(sites), 0.5), [12.0, 12.0])
    net = ContactNetwork.from_packing(packing)
    index = {s: k for k, s in enumerate(sites)}
    info = {
        "index": index,
        "patch": [index[s] for s in patch],
        "wheel": [index[s] for s in wheel],
        "bridges": [tuple(sorted((index[a], index[b])))
                    for a, b in (((2, 1), (1, 1)), ((2, 1), (2, 0)), ((3, 0), (2, 0)))],
        "center": (5.0 + 0.5, 5.0 + 0.5),
        "size": 11.0,
    }
    return net, info


def triangular_crystal(nx: int = 8, ny: int = 8, a: float = A) -> Packing:
    """Equal disks on a compressed triangular lattice filling a periodic box."""
    h = a * np.sqrt(3) / 2
    pts = [((i + 0.5 * (j % 2)) * a + 0.1, j * h + 0.1) for j in range(ny) for i in range(nx)]
    return Packing(np.array(pts), np.full(len(pts), 0.5), [nx * a, ny * h])
