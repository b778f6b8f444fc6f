"""Shared fixtures for session tests: a small real scene, a frontier session, a snapshot diff."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def lab_home(tmp_path, monkeypatch):
    """Every test writes its uploads and training runs under its own LAB_HOME."""
    home = tmp_path / "lab_home"
    monkeypatch.setenv("LAB_HOME", str(home))
    return home


@pytest.fixture
def frontier_session():
    from lab.baselines import FrontierAgent
    from lab.scenes import DEFAULT_SCENE
    from lab.session import Session

    s = Session(DEFAULT_SCENE, agent=FrontierAgent(10), goals=10, seed=3)
    yield s
    s.close()


@pytest.fixture
def same_snapshot():
    """``same_snapshot(a, b)`` asserts two snapshots hold equal values."""
    return assert_same_snapshot


def assert_same_snapshot(a: dict, b: dict) -> None:
    """Two snapshots hold equal values (arrays compared element-wise)."""
    assert a.keys() == b.keys()
    for key in a:
        assert_same_value(a[key], b[key], key)


def assert_same_value(x, y, where: str) -> None:
    if isinstance(x, dict):
        assert isinstance(y, dict) and x.keys() == y.keys(), where
        for k in x:
            if where == "train" and k == "elapsed_s":
                continue
            assert_same_value(x[k], y[k], f"{where}.{k}")
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray) and x.shape == y.shape, where
        np.testing.assert_array_equal(x, y, err_msg=where)
    elif isinstance(x, (tuple, list)):
        assert len(x) == len(y), where
        for i, (u, v) in enumerate(zip(x, y)):
            assert_same_value(u, v, f"{where}[{i}]")
    else:
        assert x == y, where
