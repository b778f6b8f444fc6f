"""The square map frame that covers a scene, its M x M observation maps and the G x G goal grid.

The frame is the smallest square of whole scene cells that holds the scene grid, centred on
it: ``n = max(H, W)`` cells of side, the grid placed at row/column offset ``(pad_r, pad_c)``.
Goal cell ``k = gi * G + gj`` (row-major; row ``gi`` along +y from the frame's lowest y, column
``gj`` along +x) covers the frame cells ``[gi*n//G, (gi+1)*n//G) x [gj*n//G, (gj+1)*n//G)``.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from lab.scenes.scene import Scene


@numba.njit(cache=True, nogil=True)
def _pool_max(src, pad_r, pad_c, n, m, out):
    """Max-pool (or nearest-upsample) ``src`` placed in an n x n square into ``out [m, m]``."""
    H, W = src.shape
    for a in range(m):
        r0 = (a * n) // m
        r1 = max(((a + 1) * n) // m, r0 + 1)
        for b in range(m):
            c0 = (b * n) // m
            c1 = max(((b + 1) * n) // m, c0 + 1)
            v = 0
            for r in range(r0 - pad_r, r1 - pad_r):
                if r < 0 or r >= H:
                    continue
                for c in range(c0 - pad_c, c1 - pad_c):
                    if 0 <= c < W and src[r, c]:
                        v = 1
                        break
                if v:
                    break
            out[a, b] = v


@dataclasses.dataclass(frozen=True)
class MapFrame:
    """Square frame of `n` scene cells at offset (pad_r, pad_c), with a G x G goal grid.

    Attributes:
      x0, y0: metric corner (lowest x, lowest y); side: metres.
    """

    x0: float
    y0: float
    side: float
    n: int
    pad_r: int
    pad_c: int
    res: float
    goals: int

    @staticmethod
    def of(scene: Scene, goals: int) -> "MapFrame":
        h, w = scene.shape
        n = max(h, w)
        pad_r, pad_c = (n - h) // 2, (n - w) // 2
        res = scene.resolution
        return MapFrame(
            scene.origin[0] - pad_c * res,
            scene.origin[1] - pad_r * res,
            n * res,
            n,
            pad_r,
            pad_c,
            res,
            int(goals),
        )

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x0, self.y0, self.side)

    def _bounds(self, g: int) -> tuple[int, int]:
        return (g * self.n) // self.goals, ((g + 1) * self.n) // self.goals

    def check_action(self, action) -> int:
        a = int(action)
        if a != action or not 0 <= a < self.goals * self.goals:
            raise ValueError(
                f"goal action must be an integer in [0, {self.goals * self.goals}), got {action!r}"
            )
        return a

    def cell_center(self, action: int) -> tuple[float, float]:
        """Metric centre of goal cell `action`."""
        gi, gj = divmod(self.check_action(action), self.goals)
        step = self.side / self.goals
        return self.x0 + (gj + 0.5) * step, self.y0 + (gi + 0.5) * step

    def goal_of_xy(self, x: float, y: float) -> int:
        """The goal cell holding metric (x, y) (clamped into the frame)."""
        step = self.side / self.goals
        gj = min(max(int(math.floor((x - self.x0) / step)), 0), self.goals - 1)
        gi = min(max(int(math.floor((y - self.y0) / step)), 0), self.goals - 1)
        return gi * self.goals + gj

    def region(self, action: int) -> tuple[int, int, int, int]:
        """Scene-grid cells (row0, row1, col0, col1), half-open, of goal cell `action`."""
        gi, gj = divmod(self.check_action(action), self.goals)
        r0, r1 = self._bounds(gi)
        c0, c1 = self._bounds(gj)
        return r0 - self.pad_r, r1 - self.pad_r, c0 - self.pad_c, c1 - self.pad_c

    def any_per_goal(self, mask: np.ndarray) -> np.ndarray:
        """``[H, W] bool`` scene-grid mask -> ``[G*G] bool``: does each goal cell hold a True."""
        sq = np.zeros((self.n, self.n), bool)
        h, w = mask.shape
        sq[self.pad_r : self.pad_r + h, self.pad_c : self.pad_c + w] = mask
        starts = np.array([self._bounds(g)[0] for g in range(self.goals)])
        red = np.logical_or.reduceat(np.logical_or.reduceat(sq, starts, axis=0), starts, axis=1)
        return red.ravel()

    def resample(self, maps: list[np.ndarray], m: int) -> np.ndarray:
        """Scene-grid bool maps -> ``[len(maps), m, m] uint8`` over the frame (max-pooled)."""
        out = np.zeros((len(maps), m, m), np.uint8)
        for k, src in enumerate(maps):
            _pool_max(
                np.ascontiguousarray(src, np.bool_), self.pad_r, self.pad_c, self.n, m, out[k]
            )
        return out

    def to_grid(self, maps: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """``[..., m, m]`` maps over the frame -> ``[..., H, W]`` on the scene grid (nearest).

        The inverse of `resample` up to pooling, e.g. to plan on a map a network predicted.
        """
        maps = np.asarray(maps)
        m = maps.shape[-1]
        if maps.shape[-2] != m:
            raise ValueError(f"frame maps must be square, got shape {maps.shape}")
        h, w = shape
        rows = ((np.arange(h) + self.pad_r + 0.5) * m / self.n).astype(np.int64).clip(0, m - 1)
        cols = ((np.arange(w) + self.pad_c + 0.5) * m / self.n).astype(np.int64).clip(0, m - 1)
        return maps[..., rows[:, None], cols[None, :]]
