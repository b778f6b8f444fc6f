"""The utility frontier: its score (gain against path and turning cost) and an episode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.baselines import UtilityFrontierAgent
from lab.baselines.utility_frontier import region_utility
from lab.evaluation.registry import make_agent
from lab.scenes import FREE, OBSTACLE, finalize_scene
from lab.sim.fmm import BIG

from .test_baselines import _episode

RES = 0.05


def _explored(shape=(200, 200)):
    return np.ones(shape, bool)


def test_more_unknown_in_sensor_range_scores_higher():
    explored = _explored()
    explored[150:200, 150:200] = False  # unknown floor near the second point only
    mins = np.array([60.0, 60.0])
    pos = [(40, 160), (160, 160)]
    u = region_utility(mins, pos, explored, (5.0, 5.0, 0.0), (100, 100), RES, lam=0.05)
    assert u[1] > u[0] == 0.0


def test_a_point_behind_the_robot_costs_its_turn():
    explored = _explored()
    explored[:, :20] = False
    explored[:, 180:] = False  # the same unknown strip on either side
    mins = np.array([80.0, 80.0])
    pos = [(100, 180), (100, 20)]  # ahead (heading 0 = +columns) and behind
    u = region_utility(mins, pos, explored, (5.0, 5.0, 0.0), (100, 100), RES, lam=0.05)
    assert u[0] > u[1] > 0
    # 180 degrees are 18 turns of 10 degrees: exp(-lam * 18) between the two
    assert math.isclose(u[1] / u[0], math.exp(-0.05 * 18), rel_tol=1e-6)


def test_farther_costs_more_and_zero_weight_is_pure_gain():
    explored = _explored()
    explored[90:110, 150:200] = False
    mins = np.array([40.0, 400.0])
    pos = [(100, 150), (100, 150)]
    u = region_utility(mins, pos, explored, (5.0, 5.0, 0.0), (100, 100), RES, lam=0.05)
    assert u[0] > u[1]
    g = region_utility(mins, pos, explored, (5.0, 5.0, 0.0), (100, 100), RES, lam=0.0)
    assert g[0] == g[1] == float((~explored).sum())


def test_unreachable_regions_come_last():
    explored = _explored()
    explored[:50] = False
    u = region_utility(np.array([BIG, 30.0]), [(10, 10), (100, 120)], explored,
                       (5.0, 5.0, 0.0), (100, 100), RES, lam=0.05)
    assert u[0] == -np.inf and u[1] >= 0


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
