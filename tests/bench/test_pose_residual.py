"""benchmarks/pose_residual.py: its statistics on poses made by hand."""

import sys
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))

import pose_residual


def _rows(head_fn, seed=0):
    rng = np.random.default_rng(seed)
    ep = np.repeat(np.arange(4), 50)
    true = rng.uniform(0, 10, (200, 2))
    offset = np.repeat(rng.normal(0, 0.3, (4, 2)), 50, axis=0)
    est = true - offset - rng.normal(0, 0.1, (200, 2))
    return np.column_stack([ep, est, head_fn(est, true, rng), true])


def test_a_head_that_copies_the_estimate_knows_nothing():
    s = pose_residual.summarise(_rows(lambda e, t, rng: e + rng.normal(0, 0.1, e.shape)))
    assert abs(s["correction_corr"]) < 0.2 and abs(s["best_shrink"]) < 0.2
    assert s["head_error_m"] > s["estimator_error_m"]
    assert s["offset_free_error_m"] < 0.5 * s["estimator_error_m"]  # mostly a per-episode offset


def test_a_head_that_halves_the_residual_is_found():
    s = pose_residual.summarise(_rows(lambda e, t, rng: e + 0.5 * (t - e)))
    assert s["correction_corr"] > 0.99 and abs(s["best_shrink"] - 2.0) < 1e-6
    assert s["best_shrink_error_m"] < 1e-4
    assert abs(s["head_error_m"] - 0.5 * s["estimator_error_m"]) < 1e-4

