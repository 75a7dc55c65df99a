"""Task ids: stable, input-determined, version policy; expansion; pure execution."""

from __future__ import annotations

import pytest

from rigidpts.study import tasks
from rigidpts.study.spec import parse_spec
from rigidpts.study.tasks import center_fractions, execute, expand, task_id


def spec(seeds=2, centers=2, dphi=(0.02, 0.1), **measure):
    return parse_spec({"packings": {"n": [16, 24], "seeds": seeds, "dphi": list(dphi),
                                    "jamming_tol": 1e-4},
                       "boundaries": {"centers": centers},
                       "measure": measure or {"nullity": {}}})


def ids(s):
    packs, meas = expand(s)
    return [t.id for t in packs], [t.id for t in meas]


def test_golden_id():
    # the canonical form (sorted keys, compact, repr floats, "compat" + "inputs") is part
    # of the store format: changing it orphans every store
    assert tasks.canonical_json({"a": 0.1, "b": [1, "x"]}) == '{"a":0.1,"b":[1,"x"]}'
    assert task_id({"kind": "packing", "n": 30}) == task_id({"n": 30, "kind": "packing"})
    if tasks.COMPAT == "0.1":
        assert task_id({"kind": "packing", "n": 30}) == "7dc7a2c4e552bd6c"


def test_ids_are_stable_and_unique():
    a, b = ids(spec()), ids(spec())
    assert a == b
    flat = a[0] + a[1]
    assert len(set(flat)) == len(flat)


def test_ids_follow_inputs():
    p0, m0 = ids(spec())
    p1, m1 = ids(spec(seeds=3))                   # one more seed: old tasks kept
    assert set(p0) < set(p1) and set(m0) < set(m1)
    p2, m2 = ids(spec(centers=3))                 # more centres: old centres kept
    assert p2 == p0 and set(m0) < set(m2)
    p3, m3 = ids(spec(dphi=(0.02, 0.05, 0.1)))    # a new dphi changes every trajectory
    assert not set(p3) & set(p0) and not set(m3) & set(m0)
    _, m4 = ids(spec(nullity={"method": "exact"}))
    assert not set(m4) & set(m0)


def test_compat_version_enters_ids(monkeypatch):
    before = task_id({"n": 1})
    monkeypatch.setattr(tasks, "COMPAT", "9.9")
    assert task_id({"n": 1}) != before


def test_center_prefix_and_first_centre():
    c = center_fractions(0, 30, 1, 5)
    assert c[0] == [0.5, 0.5] and c[:3] == center_fractions(0, 30, 1, 3)
    assert all(0 <= u < 1 and 0 <= v < 1 for u, v in c)
    assert c != center_fractions(1, 30, 1, 5)


def test_execute_is_pure_and_deterministic():
    packs, meas = expand(spec(seeds=1))
    r1, r2 = execute(packs[0]), execute(packs[0])
    assert r1.packings is not None and len(r1.rows) == 2
    assert [p.positions.tobytes() for p in r1.packings] == \
        [p.positions.tobytes() for p in r2.packings]
    m = next(t for t in meas if t.depends == packs[0].id)
    res = execute(m, r1.packings[m.inputs["frame"]])
    assert res.rows and {r["task_id"] for r in res.rows} == {m.id}
    assert all(r["error"] == 0.0 for r in res.rows)
    with pytest.raises(ValueError, match="needs its packing"):
        execute(m)
