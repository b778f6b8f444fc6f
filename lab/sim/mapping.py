"""Depth -> top-down maps, as ANS's map builder does it.

The depth frame becomes a point cloud (every 2nd pixel, ``du_scale = 2``), points farther than
the vision range (64 cells = 3.2 m of z-depth) are dropped, the rest are placed with the sensor
pose and binned by height above the floor: below 0.25 m (floor), 0.25-1.5 m (obstacle), above.
A cell is *obstacle* once a point fell in its obstacle bin and *explored* once any point fell in
it; both accumulate over the episode (ANS adds counts and thresholds at one point).

Each point is pushed 10 um further along its ray before binning: a point on a wall face lies
exactly on a cell boundary, and the nudge puts it in the wall's cell rather than the free cell
in front of it, whichever way the ray runs (float32 depth is good to ~0.4 um at 3 m).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lab.scenes.scene import CAMERA_HEIGHT, OBSTACLE_BAND

VISION_RANGE_M = 3.2  # 64 cells
DU_SCALE = 2
_NUDGE = 1e-5


@numba.njit(cache=True, nogil=True)
def integrate_depth(
    depth,  # [S, S] float32 z-depth, metres
    x,
    y,
    heading,  # sensor pose
    ox,
    oy,
    res,
    cam_h,
    band_lo,
    band_hi,
    vision_range,
    du,
    obstacle,  # [H, W] bool, updated in place
    explored,  # [H, W] bool, updated in place
    explorable,  # [H, W] bool, counts newly explored explorable cells
    new_obstacle,  # [K, 2] int64 scratch, receives newly obstacle cells
):
    """Add one frame to the maps.

    Returns:
      (number of new obstacle cells written to ``new_obstacle``, number of newly explored
      explorable cells).
    """
    S = depth.shape[0]
    H, W = obstacle.shape
    f = S / 2.0
    c0 = S / 2.0 - 0.5
    fx, fy = math.cos(heading), math.sin(heading)
    rx, ry = math.sin(heading), -math.cos(heading)
    n_obs = 0
    n_cov = 0
    K = new_obstacle.shape[0]
    for v in range(0, S, du):
        yc = (c0 - v) / f
        for u in range(0, S, du):
            d = depth[v, u]
            if not (d > 0.0) or d > vision_range:
                continue
            xc = (u - c0) / f
            d = d + _NUDGE
            z = cam_h + yc * d
            wx = x + d * (fx + xc * rx)
            wy = y + d * (fy + xc * ry)
            j = int(math.floor((wx - ox) / res))
            i = int(math.floor((wy - oy) / res))
            if i < 0 or i >= H or j < 0 or j >= W:
                continue
            if not explored[i, j]:
                explored[i, j] = True
                if explorable[i, j]:
                    n_cov += 1
            if band_lo <= z < band_hi and not obstacle[i, j]:
                obstacle[i, j] = True
                if n_obs < K:
                    new_obstacle[n_obs, 0] = i
                    new_obstacle[n_obs, 1] = j
                n_obs += 1
    return n_obs, n_cov


class Mapper:
    """The robot's accumulated obstacle and explored maps at the scene's 5 cm resolution.

    Attributes:
      obstacle, explored: ``[H, W] bool``.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        origin: tuple[float, float],
        res: float,
        explorable: np.ndarray,
    ):
        self.origin = (float(origin[0]), float(origin[1]))
        self.res = float(res)
        self.obstacle = np.zeros(shape, bool)
        self.explored = np.zeros(shape, bool)
        self.explorable = np.ascontiguousarray(explorable, dtype=bool)
        self.covered_cells = 0  # explored AND explorable
        self._scratch = np.zeros((8192, 2), np.int64)

    def integrate(self, depth: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
        """Add a depth frame ``[S, S]`` seen from sensor `pose`.

        Returns:
          ``[n, 2] int64`` (row, col) of the cells that became obstacle.
        """
        points = ((depth.shape[0] + DU_SCALE - 1) // DU_SCALE) ** 2
        if len(self._scratch) < points:  # one slot per point: never overflows
            self._scratch = np.zeros((points, 2), np.int64)
        n_obs, n_cov = integrate_depth(
            depth,
            pose[0],
            pose[1],
            pose[2],
            self.origin[0],
            self.origin[1],
            self.res,
            CAMERA_HEIGHT,
            OBSTACLE_BAND[0],
            OBSTACLE_BAND[1],
            VISION_RANGE_M,
            DU_SCALE,
            self.obstacle,
            self.explored,
            self.explorable,
            self._scratch,
        )
        self.covered_cells += n_cov
        return self._scratch[:n_obs].copy()
