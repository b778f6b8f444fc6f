"""Random and frontier agents: the interface, and frontier's coverage on the small scene."""

from __future__ import annotations

import numpy as np
import pytest

from lab.baselines import FrontierAgent, RandomAgent
from lab.env import ExplorationEnv
from lab.scenes import FREE, OBSTACLE, SMALL_SCENE, finalize_scene, load_scene


def _episode(agent, scene, seed, **kw):
    env = ExplorationEnv(scenes=scene, goals=agent.goals, **kw)
    obs, info = env.reset(seed=seed)
    agent.reset(obs, info, seed=seed)
    actions = []
    while True:
        d = agent.act(obs, info)
        actions.append((d.action, info["valid_goals"].copy()))
        obs, _, _, truncated, info = env.step(d.action)
        if truncated:
            return info, actions


@pytest.mark.slow
def test_frontier_covers_the_small_scene():
    scene = load_scene(SMALL_SCENE)
    assert 20 <= scene.explorable_m2 <= 40
    for seed in (0, 1):
        info, _ = _episode(FrontierAgent(goals=10), scene, seed)
        assert info["steps"] == 1000
        assert info["coverage_ratio"] >= 0.9, (seed, info["coverage_ratio"])


def test_random_agent_picks_valid_goals_reproducibly():
    scene = load_scene(SMALL_SCENE)
    kw = dict(frame_size=32, map_size=32, max_steps=120)
    info_a, acts_a = _episode(RandomAgent(goals=4, seed=3), scene, 0, **kw)
    info_b, acts_b = _episode(RandomAgent(goals=4, seed=3), scene, 0, **kw)
    assert [a for a, _ in acts_a] == [a for a, _ in acts_b]
    assert all(valid[a] for a, valid in acts_a)
    assert info_a["coverage_m2"] == info_b["coverage_m2"]


def test_frontier_on_a_two_room_scene():
    grid = np.full((64, 128), OBSTACLE, np.uint8)
    grid[2:62, 2:62] = FREE
    grid[2:62, 66:126] = FREE
    grid[22:42, 62:66] = FREE  # 1 m door
    scene = finalize_scene("two-rooms", "test:two-rooms", grid, start_poses=[(1.5, 1.5, 0.0)])
    info, _ = _episode(FrontierAgent(goals=10), scene, 0, frame_size=64, max_steps=400)
    assert info["coverage_ratio"] >= 0.85


def test_bad_valid_goal_shape():
    with pytest.raises(ValueError, match="valid_goals"):
        RandomAgent(goals=4).act({}, {"valid_goals": np.ones(9, bool)})
