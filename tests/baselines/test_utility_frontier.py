"""The utility frontier agent: its weight and an episode (its score: tests/sim)."""

from __future__ import annotations

import numpy as np
import pytest

from lab.baselines import UtilityFrontierAgent
from lab.evaluation.registry import make_agent
from lab.scenes import FREE, OBSTACLE, finalize_scene

from .test_baselines import _episode


def test_bad_weight_is_refused():
    with pytest.raises(ValueError, match="lam"):
        UtilityFrontierAgent(lam=float("nan"))
    with pytest.raises(ValueError, match="lam"):
        UtilityFrontierAgent(lam=-1)


def test_utility_by_name_and_its_episode_on_two_rooms():
    assert isinstance(make_agent("utility"), UtilityFrontierAgent)
    grid = np.full((64, 128), OBSTACLE, np.uint8)
    grid[2:62, 2:62] = FREE
    grid[2:62, 66:126] = FREE
    grid[22:42, 62:66] = FREE  # 1 m door
    scene = finalize_scene("two-rooms", "test:two-rooms", grid, start_poses=[(1.5, 1.5, 0.0)])
    info, actions = _episode(UtilityFrontierAgent(goals=10), scene, 0, frame_size=64,
                             max_steps=400)
    assert all(valid[a] for a, valid in actions)
    assert info["coverage_ratio"] >= 0.85
