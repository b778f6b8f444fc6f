"""The shipped NTS agents load and run an episode end to end (short) in the real env."""

from __future__ import annotations

import numpy as np
import pytest

from lab.evaluation import evaluate
from lab.nts import make_agent, shipped_checkpoint

NOISE_CHECKPOINT = shipped_checkpoint(10).with_name("nts10-noise.ckpt")


def test_shipped_checkpoints_are_small():
    total = 0
    for path in (shipped_checkpoint(10), shipped_checkpoint(4), NOISE_CHECKPOINT):
        assert path.is_file(), f"missing shipped checkpoint {path}"
        size = path.stat().st_size
        assert size <= 20 * 2**20, f"{path} is {size / 2**20:.1f} MB"
        total += size
    assert total <= 20 * 2**20


def test_the_noise_trained_agent_says_how_it_was_trained():
    agent = make_agent(checkpoint=NOISE_CHECKPOINT, goals=10)
    assert agent.cfg.noise and agent.cfg.pose_estimator
    assert not make_agent(goals=10).cfg.noise  # the default NTS-10 was trained noise-free


@pytest.mark.slow
@pytest.mark.parametrize("goals", [10, 4])
def test_shipped_agent_runs_an_episode(goals):
    agent = make_agent(goals=goals)  # the shipped checkpoint
    assert agent.goals == goals and agent.name == f"nts-{goals}"
    result = evaluate(agent, "val", episodes=1, seed=3, max_steps=75)
    ep = result["episodes"][0]
    assert ep["steps"] == 75 and ep["decisions"] >= 3
    assert 0.0 < ep["coverage_ratio"] <= 1.0
    summary = agent.slam_summary()
    assert 0.0 <= summary["mean_obstacle_iou"] <= 1.0 and 0.0 <= summary["mean_explored_iou"] <= 1.0
    assert np.isfinite(summary["mean_pose_error_m"])
    for key in ("obstacle_iou", "explored_iou", "pose_error_m", "auc_ratio"):
        assert key in ep, key
