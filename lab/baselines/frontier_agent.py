"""Frontier-based exploration (Yamauchi 1997) over the env's goal cells.

Each decision: frontier cells (free explored cells with an unknown 4-neighbour, on the robot's
own map, after closing one-cell holes that the every-2nd-pixel point cloud leaves in far floor)
are grouped into 8-connected regions and tiny ones dropped; the nearest region by geodesic
distance from the robot (FMM over the planner's traversible map) is chosen, and its nearest
point is the target. The action is the goal cell whose driven-to point (the env snaps a goal
cell to its reachable cell nearest the cell centre) lies closest to that target. A target whose
decision ended blocked, unreachable or stuck, or gained almost no coverage, or that was aimed
at twice and is still a frontier (e.g. a niche whose floor the camera cannot see), is
blacklisted for the episode, so the agent replans instead of looping.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from lab.env.agent import Decision
from lab.sim.fmm import BIG
from lab.sim.frontier import closed_frontier_regions
from lab.sim.goal_utility import distance_from, goal_points, robot_cell

_BLACKLIST_CELLS = 10  # 0.5 m around a failed target
# The camera sees the floor only from ~1.25 m ahead and maps up to 3.2 m, so a frontier point
# nearer than ~3 m is mostly the robot's own blind spot, cleared by turning rather than driving:
# such points are skipped while farther ones exist. 60 cells (3 m) and regions of >= 30 cells
# were chosen on train-split scenes 0-5 (ahead of 1.5 m and 10 cells there).
MIN_TARGET_CELLS = 60
_MAX_TRIES = 2  # decisions aimed at (nearly) the same frontier point before it is dropped
_MIN_GAIN_M2 = 0.05


class FrontierAgent:
    """Nearest-frontier exploration.

    Args:
      goals: G of the env's G x G goal grid.
      min_region: frontier regions with fewer cells are ignored.
      seed: for the fallback (no frontier left) random choice.
      min_distance: frontier points nearer than this many cells (geodesic) are skipped while
        farther ones exist.
    """

    name = "frontier"

    def __init__(
        self,
        goals: int = 10,
        min_region: int = 30,
        seed: int | None = 0,
        min_distance: int = MIN_TARGET_CELLS,
    ):
        self.goals = int(goals)
        self.min_distance = float(min_distance)
        self.min_region = int(min_region)
        self.rng = np.random.default_rng(seed)
        self._blacklist: list[tuple[int, int]] = []
        self._tries: dict[tuple[int, int], int] = {}
        self._last: tuple[tuple[int, int], int, float] | None = None

    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._blacklist = []
        self._tries = {}
        self._last = None

    def _learn(self, info: dict) -> None:
        if self._last is None:
            return
        target, _, cov = self._last
        failed = info.get("end_reason") in ("blocked", "unreachable", "stuck")
        if failed or info["coverage_m2"] < cov + _MIN_GAIN_M2:
            self._blacklist.append(target)

    def _rank(self, mins: np.ndarray, pos: list, obs: dict, info: dict,
              robot: tuple[int, int]) -> np.ndarray:
        """The order in which to try the frontier regions: nearest first. ``mins [n]`` are
        the regions' geodesic distances in cells (BIG: unreachable), ``pos`` their nearest
        points (row, col), `robot` the robot's cell; obs and info are for agents that weigh
        more than distance."""
        return np.argsort(mins, kind="stable")

    def act(self, obs: dict, info: dict) -> Decision:
        self._learn(info)
        G = self.goals
        obstacle = np.asarray(info["map_obstacle"], bool)
        explored = np.asarray(info["map_explored"], bool)
        res = float(info["resolution"])
        ox, oy = info["grid_origin"]
        H, W = obstacle.shape
        ri, ci = robot_cell(info, obs["pose"])

        labels, n = closed_frontier_regions(obstacle, explored, self.min_region)
        dist = distance_from(info, (ri, ci))  # [H, W] cells from the robot
        near = ndimage.minimum_filter(dist, size=5)  # frontier cells may hug walls
        if self._blacklist and n:
            bl = np.zeros((H, W), bool)
            for r, c in self._blacklist:
                bl[
                    max(r - _BLACKLIST_CELLS, 0) : r + _BLACKLIST_CELLS + 1,
                    max(c - _BLACKLIST_CELLS, 0) : c + _BLACKLIST_CELLS + 1,
                ] = True
            labels = np.where(bl, 0, labels)
        target = None
        if n:
            ids = np.arange(1, n + 1)
            near_f = np.where(labels > 0, near, BIG)
            far = np.where(near_f >= self.min_distance, near_f, BIG)
            use = far if (far < BIG).any() else near_f
            mins = np.asarray(ndimage.minimum(use, labels, ids), np.float64)
            pos = ndimage.minimum_position(use, labels, ids)
            for k in self._rank(mins, pos, obs, info, (ri, ci)):
                if not mins[k] < BIG:
                    break
                cand = (int(pos[k][0]), int(pos[k][1]))
                key = (cand[0] // _BLACKLIST_CELLS, cand[1] // _BLACKLIST_CELLS)
                if self._tries.get(key, 0) >= _MAX_TRIES:
                    self._blacklist.append(cand)  # went there twice, still a frontier: unseeable
                    continue
                self._tries[key] = self._tries.get(key, 0) + 1
                target = cand
                break
        valid = np.asarray(info["valid_goals"], bool)
        if target is None:
            choices = np.flatnonzero(valid) if valid.any() else np.arange(G * G)
            action = int(self.rng.choice(choices))
            self._last = None
            return Decision(action=action, extras={"frontier": None})

        points = goal_points(dist < BIG, info, G, (ri, ci), np.flatnonzero(valid))
        best, action = math.inf, None
        for a, p in points.items():
            d = math.hypot(p[0] - target[0], p[1] - target[1])
            if d < best:
                best, action = d, a
        if action is None:
            action = int(self.rng.choice(np.flatnonzero(valid))) if valid.any() else 0
        self._last = (target, action, float(info["coverage_m2"]))
        tx, ty = ox + (target[1] + 0.5) * res, oy + (target[0] + 0.5) * res
        return Decision(action=action, extras={"frontier": (tx, ty), "regions": n})
