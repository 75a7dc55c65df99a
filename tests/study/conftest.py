"""A tiny study (two small N, two seeds, two dphi) and helpers to compare stores."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rigidpts.study.store import done_ids, read_frame

TINY = """\
name = "tiny"
[packings]
n = [16, 24]
seeds = 2
dphi = [0.02, 0.1]
jamming_tol = 1e-4
[boundaries]
centers = 2
[measure.nullity]
[measure.terms]
n = [16]
centers = 1
"""
TINY_TASKS = 4 + 2 * 2 * 2 * 2 + 2 * 2  # packings, nullity (2 N x 2 seeds x 2 dphi x 2 c), terms
TIMING = ("seconds", "task_seconds", "jamming_seconds", "setup_seconds")


@pytest.fixture
def tiny_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def run_once(tmp_path_factory, name: str, text: str) -> Path:
    """The study file ``text`` run in-process into ``<new dir>/store`` (file beside it)."""
    from rigidpts.study import run_study

    root = tmp_path_factory.mktemp(name)
    (root / f"{name}.toml").write_text(text)
    run_study(root / f"{name}.toml", root / "store", workers=1, progress=False)
    return root / "store"


@pytest.fixture(scope="session")
def tiny_store(tmp_path_factory) -> Path:
    """The tiny study run once, in-process."""
    return run_once(tmp_path_factory, "tiny", TINY)


def store_frames(root: Path) -> dict[str, pd.DataFrame]:
    """Every table without its timing columns, sorted by task and size."""
    out = {}
    for kind in sorted(done_ids(root)):
        df = read_frame(root, kind)
        df = df.drop(columns=[c for c in TIMING if c in df.columns])
        keys = [c for c in ("task_id", "frame", "size") if c in df.columns]
        out[kind] = df.sort_values(keys).reset_index(drop=True)
    return out


def assert_same_store(a: Path, b: Path) -> None:
    fa, fb = store_frames(a), store_frames(b)
    assert sorted(fa) == sorted(fb)
    for kind in fa:
        pd.testing.assert_frame_equal(fa[kind], fb[kind], check_exact=True)
        assert not fa[kind].duplicated(["task_id", *(["size"] if "size" in fa[kind] else
                                                     ["frame"])]).any()
