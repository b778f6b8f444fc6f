"""Utility frontier exploration: each frontier region scored by its expected information gain
against its path cost, turning included (after González-Baños and Latombe's ``gain *
exp(-lambda * cost)``), instead of by distance alone.

Gain is the unknown cells of the robot's map within sensor range (a square of the camera's
3.2 m depth around the region's nearest point, counted from an integral image, so each
region costs O(1)); cost is the low-level steps to get there: the geodesic distance over
0.25 m per forward step, plus one step per 10 degree turn from the robot's heading towards the
point. The rest (regions, blacklists, the goal cell nearest the target) is the nearest-frontier
agent's. The trade-off `lam` was tuned on `hard-train` scenes only (`benchmarks/tune_utility.py`).
"""

from __future__ import annotations

import math

import numpy as np

from lab.baselines.frontier_agent import FrontierAgent
from lab.sim.goal_utility import LAMBDA, point_utility


class UtilityFrontierAgent(FrontierAgent):
    """Frontier exploration by utility: the region with the best ``gain * exp(-lam * cost)``
    first (see the module docstring).

    Args:
      goals: G of the env's G x G goal grid.
      lam: the cost weight, per low-level step.
      frontier_kw: min_region, seed, min_distance, as `FrontierAgent`.
    """

    name = "utility"

    def __init__(self, goals: int = 10, *, lam: float = LAMBDA, **frontier_kw):
        super().__init__(goals, **frontier_kw)
        if not (math.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam must be a finite number >= 0, got {lam!r}")
        self.lam = float(lam)

    def _rank(self, mins: np.ndarray, pos: list, obs: dict, info: dict,
              robot: tuple[int, int]) -> np.ndarray:
        pose = tuple(float(v) for v in obs["pose"][:3])
        explored = np.asarray(info["map_explored"], bool)
        utility = point_utility(mins, pos, explored, pose[2], robot, float(info["resolution"]),
                                self.lam)
        return np.argsort(-utility, kind="stable")
