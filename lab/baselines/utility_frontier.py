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

import cv2
import numpy as np

from lab.baselines.frontier_agent import FrontierAgent
from lab.sim.fmm import BIG
from lab.sim.mapping import VISION_RANGE_M
from lab.sim.motion import FORWARD_STEP, TURN_ANGLE

LAMBDA = 0.05  # per low-level step: gain halves every ~14 steps (3.5 m) of extra cost


def region_utility(
    mins: np.ndarray, pos: list, explored: np.ndarray, pose: tuple[float, float, float],
    robot: tuple[int, int], resolution: float, lam: float,
) -> np.ndarray:
    """``[n]`` utilities of the regions whose nearest points ``pos`` lie ``mins [n]`` cells
    (geodesic; BIG: unreachable, utility -inf) from the robot at cell ``robot`` with heading
    ``pose[2]``, on a map whose seen cells are ``explored [H, W]``."""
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
        turn = abs(math.remainder(bearing - float(pose[2]), math.tau))
        cost = mins[k] / cells_per_step + turn / TURN_ANGLE
        out[k] = gain * math.exp(-lam * cost)
    return out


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
        utility = region_utility(mins, pos, explored, pose, robot, float(info["resolution"]),
                                 self.lam)
        return np.argsort(-utility, kind="stable")
