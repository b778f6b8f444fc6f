"""The goal cells' driven-to points and their exploration utility on the robot's own map.

A goal cell's driven-to point is where the env's planner takes the robot: the reachable cell
nearest the cell's centre, within the cell. Its utility is the utility frontier's
``gain * exp(-lam * cost)`` (`lab.baselines.utility_frontier`): the unknown cells within
sensor range of the point against the low-level steps to reach it, turning included.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from lab.sim.fmm import BIG, fmm_distance
from lab.sim.mapping import VISION_RANGE_M
from lab.sim.motion import FORWARD_STEP, TURN_ANGLE
from lab.sim.planner import nearest_in

# The utility frontier's cost weight per low-level step: gain halves every ~14 steps (3.5 m)
# of extra cost; tuned on `hard-train` scenes only (`benchmarks/tune_utility.py`).
LAMBDA = 0.05
ARRIVED_CELLS = 10  # a goal the robot stands this near would end its decision at once


def robot_cell(info: dict, pose: np.ndarray) -> tuple[int, int]:
    """The scene-grid cell (row, col) of metric ``pose[:2]``, clamped into the grid."""
    H, W = np.asarray(info["traversible"]).shape
    res = float(info["resolution"])
    ox, oy = info["grid_origin"]
    ri = min(max(int(math.floor((float(pose[1]) - oy) / res)), 0), H - 1)
    ci = min(max(int(math.floor((float(pose[0]) - ox) / res)), 0), W - 1)
    return ri, ci


def distance_from(info: dict, robot: tuple[int, int]) -> np.ndarray:
    """``[H, W]`` geodesic distance in cells from ``robot`` over the planner's traversible map
    (BIG: unreachable); the robot's own cell counts as traversible."""
    t = np.array(info["traversible"], bool)
    t[robot] = True
    return fmm_distance(t, robot)


def goal_points(reach: np.ndarray, info: dict, goals: int, robot: tuple[int, int],
                actions: np.ndarray) -> dict[int, tuple[int, int]]:
    """The driven-to point (row, col) of each goal cell in ``actions`` that has one in
    ``reach [H, W] bool`` and is not where the robot stands (within `ARRIVED_CELLS`)."""
    res = float(info["resolution"])
    ox, oy = info["grid_origin"]
    x0, y0, side = info["map_frame"]
    step = side / goals
    out = {}
    for a in actions:
        gi, gj = divmod(int(a), goals)
        cx, cy = x0 + (gj + 0.5) * step, y0 + (gi + 0.5) * step
        r0 = int(round((y0 + gi * step - oy) / res))
        r1 = int(round((y0 + (gi + 1) * step - oy) / res))
        c0 = int(round((x0 + gj * step - ox) / res))
        c1 = int(round((x0 + (gj + 1) * step - ox) / res))
        p = nearest_in(reach, ((cy - oy) / res, (cx - ox) / res), (r0, r1, c0, c1))
        if p is not None and math.hypot(p[0] - robot[0], p[1] - robot[1]) >= ARRIVED_CELLS:
            out[int(a)] = p
    return out


def point_utility(
    mins: np.ndarray, pos: list, explored: np.ndarray, heading: float,
    robot: tuple[int, int], resolution: float, lam: float,
) -> np.ndarray:
    """``[n]`` utilities ``gain * exp(-lam * cost)`` of the points ``pos`` lying ``mins [n]``
    cells (geodesic; BIG: unreachable, utility -inf) from the robot at cell ``robot`` with
    ``heading``, on a map whose seen cells are ``explored [H, W]``.

    Gain: the unknown cells in a square of the camera's depth range around the point (from an
    integral image, O(1) a point). Cost: low-level steps, the geodesic distance over the
    forward step plus one step per turn from the heading towards the point.
    """
    H, W = explored.shape
    unknown = cv2.integral((~explored).astype(np.uint8))  # [H + 1, W + 1]
    reach = int(round(VISION_RANGE_M / resolution))
    cells_per_step = FORWARD_STEP / resolution
    out = np.full(len(mins), -np.inf)
    for k, (r, c) in enumerate(pos):
        if not mins[k] < BIG:
            continue
        r0, r1 = max(int(r) - reach, 0), min(int(r) + reach + 1, H)
        c0, c1 = max(int(c) - reach, 0), min(int(c) + reach + 1, W)
        gain = float(unknown[r1, c1] - unknown[r0, c1] - unknown[r1, c0] + unknown[r0, c0])
        bearing = math.atan2(r - robot[0], c - robot[1])  # rows grow with y
        turn = abs(math.remainder(bearing - heading, math.tau))
        cost = mins[k] / cells_per_step + turn / TURN_ANGLE
        out[k] = gain * math.exp(-lam * cost)
    return out


def goal_log_utility(obs: dict, info: dict, goals: int, lam: float) -> np.ndarray:
    """``[G*G]`` log(1 + utility) of every goal cell's driven-to point (`point_utility` on
    the robot's own map, from the sensor pose); -inf where a goal has no such point."""
    pose = np.asarray(obs["pose"], np.float64)
    robot = robot_cell(info, pose)
    dist = distance_from(info, robot)
    points = goal_points(dist < BIG, info, goals, robot, np.arange(goals * goals))
    out = np.full(goals * goals, -np.inf)
    if points:
        acts = np.fromiter(points, np.int64)
        pos = [points[int(a)] for a in acts]
        mins = np.array([dist[p] for p in pos], np.float64)
        u = point_utility(mins, pos, np.asarray(info["map_explored"], bool), float(pose[2]),
                          robot, float(info["resolution"]), lam)
        out[acts] = np.log1p(np.maximum(u, 0.0))
    return out
