"""Goal cells' driven-to points and the utility frontier's score (gain against path and
turning cost) on the robot's own map."""

from __future__ import annotations

import math

import numpy as np

from lab.sim.fmm import BIG
from lab.sim.goal_utility import (
    distance_from,
    goal_log_utility,
    goal_points,
    point_utility,
    robot_cell,
)

RES = 0.05


def _explored(shape=(200, 200)):
    return np.ones(shape, bool)


def test_more_unknown_in_sensor_range_scores_higher():
    explored = _explored()
    explored[150:200, 150:200] = False  # unknown floor near the second point only
    mins = np.array([60.0, 60.0])
    pos = [(40, 160), (160, 160)]
    u = point_utility(mins, pos, explored, 0.0, (100, 100), RES, lam=0.05)
    assert u[1] > u[0] == 0.0


def test_a_point_behind_the_robot_costs_its_turn():
    explored = _explored()
    explored[:, :20] = False
    explored[:, 180:] = False  # the same unknown strip on either side
    mins = np.array([80.0, 80.0])
    pos = [(100, 180), (100, 20)]  # ahead (heading 0 = +columns) and behind
    u = point_utility(mins, pos, explored, 0.0, (100, 100), RES, lam=0.05)
    assert u[0] > u[1] > 0
    # 180 degrees are 18 turns of 10 degrees: exp(-lam * 18) between the two
    assert math.isclose(u[1] / u[0], math.exp(-0.05 * 18), rel_tol=1e-6)


def test_farther_costs_more_and_zero_weight_is_pure_gain():
    explored = _explored()
    explored[90:110, 150:200] = False
    mins = np.array([40.0, 400.0])
    pos = [(100, 150), (100, 150)]
    u = point_utility(mins, pos, explored, 0.0, (100, 100), RES, lam=0.05)
    assert u[0] > u[1]
    g = point_utility(mins, pos, explored, 0.0, (100, 100), RES, lam=0.0)
    assert g[0] == g[1] == float((~explored).sum())


def test_unreachable_regions_come_last():
    explored = _explored()
    explored[:50] = False
    u = point_utility(np.array([BIG, 30.0]), [(10, 10), (100, 120)], explored,
                       0.0, (100, 100), RES, lam=0.05)
    assert u[0] == -np.inf and u[1] >= 0




def _info(trav, explored, G=4):
    """A 12 m square frame over a 240 x 240 grid at 5 cm: G x G goal cells of 60 x 60 cells."""
    return {"traversible": trav, "map_explored": explored, "resolution": RES,
            "grid_origin": (0.0, 0.0), "map_frame": (0.0, 0.0, 12.0)}


def _walled():
    trav = np.ones((240, 240), bool)
    trav[:, 120:122] = False  # a wall: the right half cannot be reached
    return trav


def test_goal_points_are_reachable_cells_in_their_goal_cell():
    info = _info(_walled(), np.zeros((240, 240), bool))
    robot = robot_cell(info, np.array([1.5, 1.5, 0.0]))  # the centre of goal cell 0
    assert robot == (30, 30)
    dist = distance_from(info, robot)
    pts = goal_points(dist < BIG, info, 4, robot, np.arange(16))
    assert 0 not in pts  # the robot stands there
    for a, (r, c) in pts.items():
        gi, gj = divmod(a, 4)
        assert gi * 60 <= r < (gi + 1) * 60 and gj * 60 <= c < (gj + 1) * 60 and c < 120
    assert set(pts) == {1, 4, 5, 8, 9, 12, 13}  # columns 2 and 3 lie behind the wall
    assert pts[1] == (29, 89) and pts[5] == (89, 89)  # at the cell centres (ties: row-major)


def test_goal_log_utility_prefers_the_near_unknown_and_rules_out_the_unreachable():
    explored = np.ones((240, 240), bool)
    explored[200:, :120] = False  # unknown floor along the bottom of the left half
    info = _info(_walled(), explored)
    obs = {"pose": np.array([1.5, 1.5, np.pi / 2], np.float32)}  # facing +y (rows)
    lu = goal_log_utility(obs, info, 4, lam=0.05)
    assert lu.shape == (16,)
    assert np.all(lu[[0, 2, 3, 6, 7, 10, 11, 14, 15]] == -np.inf)  # stood on, or unreachable
    assert np.all(np.isfinite(lu[[1, 4, 5, 8, 9, 12, 13]]))
    # the camera's 3.2 m from goal row 1 sees nothing unknown, from row 2 a strip, row 3 all
    assert lu[12] > lu[8] > lu[4] == 0.0
    assert lu[12] > lu[13]  # about the same gain, farther and off the heading
    away = goal_log_utility({"pose": np.array([1.5, 1.5, -np.pi / 2])}, info, 4, lam=0.05)
    assert away[12] < lu[12]  # facing away from it costs the turn
    np.testing.assert_allclose(lu[12] - away[12], 0.05 * 18, rtol=0.05)  # ~log of exp(-lam*18)
