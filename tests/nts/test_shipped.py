"""The shipped NTS agents: small, trained with the defaults, and they run an episode end to end
(short) in the real env."""

from __future__ import annotations

import numpy as np
import pytest

from lab.agent import load_checkpoint
from lab.evaluation import evaluate
from lab.nts import PRESETS, make_agent, shipped_checkpoint
from lab.nts.config import _legacy_pose_estimator

# How the shipped NTS-10 was trained where the lab has since dropped the setting: the one
# behaviour the code has now. (The config also records settings that never mattered to
# that run: the slam-mode warm start's policy weight and an unused temperature.)
DROPPED = {"inputs": "rgb+map", "action_encoding": "spatial", "map_memory": True,
           "pose_head": "heatmap", "pose_loss": "heatmap", "map_loss": "dice+bce",
           "frontier_min_cells": 0, "planner_map": "sensor", "warm_start_mode": "demos"}
NEVER_READ = {"warm_start_policy_weight", "temperature", "pose_huber_m"}


def test_shipped_checkpoints_are_small():
    total = 0
    for path in (shipped_checkpoint(10), shipped_checkpoint(4)):
        assert path.is_file(), f"missing shipped checkpoint {path}"
        size = path.stat().st_size
        assert size <= 20 * 2**20, f"{path} is {size / 2**20:.1f} MB"
        total += size
    assert total <= 20 * 2**20


def test_the_defaults_are_the_shipped_nts10_recipe():
    """`lab train` with no flags trains what the shipped NTS-10 was trained with, up to the
    seed: every setting its checkpoint records equals the default."""
    stored = dict(load_checkpoint(shipped_checkpoint(10)).config["nts"])
    _legacy_pose_estimator(stored)  # its boolean pose_estimator, read as the lab reads it
    defaults = PRESETS["small"].to_dict()
    for key, value in stored.items():
        if key in DROPPED:
            assert value == DROPPED[key], key
        elif key not in NEVER_READ and key != "seed":
            assert key in defaults, f"the checkpoint records {key}, which the lab lacks"
            assert defaults[key] == value, f"{key}: default {defaults[key]!r}, shipped {value!r}"
    assert set(defaults) - set(stored) <= {"seed"}, set(defaults) - set(stored)


@pytest.mark.slow
@pytest.mark.parametrize("goals", [10, 4])
def test_shipped_agent_runs_an_episode(goals):
    agent = make_agent(goals=goals)  # the shipped checkpoint
    assert agent.goals == goals and agent.name == f"nts{goals}"
    result = evaluate(agent, "val", episodes=1, seed=3, max_steps=75)
    ep = result["episodes"][0]
    assert ep["steps"] == 75 and ep["decisions"] >= 3
    assert 0.0 < ep["coverage_ratio"] <= 1.0
    summary = agent.slam_summary()
    assert 0.0 <= summary["mean_obstacle_iou"] <= 1.0 and 0.0 <= summary["mean_explored_iou"] <= 1.0
    assert np.isfinite(summary["mean_pose_error_m"])
    for key in ("obstacle_iou", "explored_iou", "pose_error_m", "auc_ratio"):
        assert key in ep, key
