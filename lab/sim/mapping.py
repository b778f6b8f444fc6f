"""Depth -> top-down maps, as ANS's map builder does it.

The depth frame becomes a point cloud (every 2nd pixel, ``du_scale = 2``), points farther than
the vision range (64 cells = 3.2 m of z-depth) are dropped, the rest are placed with the sensor
pose and binned by height above the floor: below 0.25 m (floor), 0.25-1.5 m (obstacle), above.
A cell is *obstacle* once a point fell in its obstacle bin and *explored* once any point fell in
it; both accumulate over the episode (ANS adds counts and thresholds at one point).

Optionally (``clear_ratio`` > 0, a departure from ANS) the obstacle map forgets: each frame
votes once per cell it reaches below the band's top, obstacle if a point fell in the band, floor
otherwise, and a cell with ``clear_ratio`` floor votes per obstacle vote is no longer obstacle.
Under pose noise a few frames mapped with a wrong pose leave wall points on open floor (across a
doorway, say) for the rest of the episode; later frames that see that floor clear them. Without
pose error it almost never fires: a frame sees below the band only from 1 m or more away, where
the 90 deg camera sees the whole band, and an obstacle of the extruded scenes fills its cell's
band, so that frame votes obstacle (a few cell-boundary cases an episode; figures in
`benchmarks/eval_table.md`, nineteenth session).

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
    obstacle_votes,  # [H, W] int32: frames with an obstacle-band point in the cell
    floor_votes,  # [H, W] int32: frames with points below the band in the cell, none in it
    seen,  # [H, W] int32: the last frame that put a point below the band's top in the cell
    banded,  # [H, W] int32: the last frame that put an obstacle-band point in the cell
    frame,  # this frame's id (> every id in seen / banded)
    clear_ratio,  # floor votes per obstacle vote that clear a cell (0: never)
    touched,  # [K, 2] int64 scratch (K >= number of points), cells this frame reached
    new_obstacle,  # [K, 2] int64 scratch, receives newly obstacle cells
    cleared,  # [K, 2] int64 scratch, receives cells no longer obstacle
):
    """Add one frame to the maps.

    Returns:
      (number of new obstacle cells written to ``new_obstacle``, number of cleared cells
      written to ``cleared``, number of newly explored explorable cells).
    """
    S = depth.shape[0]
    H, W = obstacle.shape
    f = S / 2.0
    c0 = S / 2.0 - 0.5
    fx, fy = math.cos(heading), math.sin(heading)
    rx, ry = math.sin(heading), -math.cos(heading)
    n_touch = 0
    n_cov = 0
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
            if z >= band_hi:
                continue  # above the band: no evidence for or against an obstacle
            if seen[i, j] != frame:
                seen[i, j] = frame
                touched[n_touch, 0] = i
                touched[n_touch, 1] = j
                n_touch += 1
            if z >= band_lo:
                banded[i, j] = frame
    # one vote per cell and frame: a frame's points are not independent evidence
    n_obs = 0
    n_clr = 0
    for k in range(n_touch):
        i, j = touched[k, 0], touched[k, 1]
        if banded[i, j] == frame:
            obstacle_votes[i, j] += 1
        else:
            floor_votes[i, j] += 1
        occupied = obstacle_votes[i, j] > 0 and not (
            clear_ratio > 0 and floor_votes[i, j] >= clear_ratio * obstacle_votes[i, j])
        if occupied and not obstacle[i, j]:
            obstacle[i, j] = True
            new_obstacle[n_obs, 0] = i
            new_obstacle[n_obs, 1] = j
            n_obs += 1
        elif obstacle[i, j] and not occupied:
            obstacle[i, j] = False
            cleared[n_clr, 0] = i
            cleared[n_clr, 1] = j
            n_clr += 1
    return n_obs, n_clr, n_cov


class Mapper:
    """The robot's accumulated obstacle and explored maps at the scene's 5 cm resolution.

    Args:
      clear_ratio: a cell seen as floor (points below the band, none in it) in this many frames
        per frame that saw an obstacle point in it stops being obstacle; 0 never clears (ANS).

    Attributes:
      obstacle, explored: ``[H, W] bool``.
      obstacle_votes, floor_votes: ``[H, W] int32`` frames that voted each way.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        origin: tuple[float, float],
        res: float,
        explorable: np.ndarray,
        clear_ratio: int = 0,
    ):
        self.origin = (float(origin[0]), float(origin[1]))
        self.res = float(res)
        self.clear_ratio = int(clear_ratio)
        self.obstacle = np.zeros(shape, bool)
        self.explored = np.zeros(shape, bool)
        self.explorable = np.ascontiguousarray(explorable, dtype=bool)
        self.covered_cells = 0  # explored AND explorable
        self.obstacle_votes = np.zeros(shape, np.int32)
        self.floor_votes = np.zeros(shape, np.int32)
        self._seen = np.zeros(shape, np.int32)
        self._banded = np.zeros(shape, np.int32)
        self._frame = 0
        self._scratch = np.zeros((3, 8192, 2), np.int64)
        self.cleared = np.zeros((0, 2), np.int64)  # the last frame's cleared cells

    def integrate(self, depth: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
        """Add a depth frame ``[S, S]`` seen from sensor `pose`.

        Returns:
          ``[n, 2] int64`` (row, col) of the cells that became obstacle; those that stopped
          being obstacle are in ``self.cleared``.
        """
        points = ((depth.shape[0] + DU_SCALE - 1) // DU_SCALE) ** 2
        if self._scratch.shape[1] < points:  # one slot per point: never overflows
            self._scratch = np.zeros((3, points, 2), np.int64)
        self._frame += 1
        n_obs, n_clr, n_cov = integrate_depth(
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
            self.obstacle_votes,
            self.floor_votes,
            self._seen,
            self._banded,
            self._frame,
            self.clear_ratio,
            self._scratch[0],
            self._scratch[1],
            self._scratch[2],
        )
        self.covered_cells += n_cov
        self.cleared = self._scratch[2, :n_clr].copy()
        return self._scratch[1, :n_obs].copy()
