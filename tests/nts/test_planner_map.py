"""planner_map="predicted": the decision's obstacle map reaches the env's planner."""

from __future__ import annotations

import numpy as np

from lab.env import Decision, ExplorationEnv
from lab.evaluation import evaluate


class _MapAgent:
    """Always the same goal; hands the planner an obstacle map (all free, or none)."""

    name = "map-agent"
    goals = 4

    def __init__(self, with_map: bool):
        self.with_map = with_map

    def reset(self, obs, info, seed=None):
        pass

    def act(self, obs, info):
        extras = {}
        if self.with_map:
            extras["planner_obstacle"] = np.zeros(np.asarray(info["gt_obstacle"]).shape, bool)
        return Decision(action=int(np.flatnonzero(info["valid_goals"])[-1]), extras=extras)


def test_evaluation_passes_the_agents_obstacle_map_to_the_planner(monkeypatch):
    calls = []
    original = ExplorationEnv.step_goal

    def spy(self, action, obstacle_map=None, sensor_pose=None):
        calls.append(obstacle_map)
        return original(self, action, obstacle_map=obstacle_map, sensor_pose=sensor_pose)

    monkeypatch.setattr(ExplorationEnv, "step_goal", spy)
    evaluate(_MapAgent(with_map=True), "val", episodes=1, seed=0, max_steps=30)
    assert calls and all(isinstance(c, np.ndarray) and c.dtype == bool for c in calls)
    calls.clear()
    evaluate(_MapAgent(with_map=False), "val", episodes=1, seed=0, max_steps=30)
    assert calls and all(c is None for c in calls)
