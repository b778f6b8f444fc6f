"""Scan-to-map matching: the robot's pose estimator under ANS noise.

ANS corrects its drifting pose sensor with a learned pose estimator; ANS's LoCoBot noise makes
odometry alone drift by a metre in 1000 steps. This is the classical counterpart, which the
simulator runs at every low-level step when asked to (``Simulator(pose_estimator=True)``).

- The depth frame's obstacle-band points (the mapper's pixels), in the robot frame, are
  scored against a likelihood field of the points of all earlier frames, each placed with
  its own refined pose and stamped into a 2 cm grid as a Gaussian (a point's score is
  log(hit * field + miss), as AMCL's likelihood-field model).
- The search is a coarse-to-fine grid of small pose offsets around the odometry's guess,
  with a Gaussian prior of the sensor's per-step noise. The best offset becomes the pose that
  the maps are built with, and the frame's points are stamped at it.
- Where the view holds nothing seen before, every offset scores alike and the prior keeps
  the guess.

The field is kept at 2 cm from the points themselves rather than read off the 5 cm obstacle
map: a raster wall face lies on a cell boundary and its points are binned into the cell
behind it, so matching against cell centres pulls every scan half a cell into the walls.

The lab departs from ANS here: the correction is hand-written, not learned (the learned
one is `lab.nts.pose_net`; docs/results.md has the errors each leaves).
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from lab.scenes.scene import CAMERA_HEIGHT, OBSTACLE_BAND
from lab.sim.mapping import DU_SCALE, VISION_RANGE_M

_MAX_POINTS = 400
FIELD_RES = 0.02  # metres per cell of the likelihood field


@numba.njit(cache=True, nogil=True)
def scan_points(depth, du, cam_h, band_lo, band_hi, vision_range, out):
    """Obstacle-band points of a depth frame in the robot frame (forward, left), metres.

    The mapper's geometry (`lab.sim.mapping.integrate_depth`), every `du`-th pixel; points of
    one column closer than 1 cm to the last one kept there are dropped (a wall repeats the
    same point down its column). Returns how many rows of ``out [K, 2]`` were written.
    """
    S = depth.shape[0]
    f = S / 2.0
    c0 = S / 2.0 - 0.5
    n = 0
    K = out.shape[0]
    for u in range(0, S, du):
        xc = (u - c0) / f
        lf = 1e9
        ll = 1e9
        for v in range(0, S, du):
            d = depth[v, u]
            if not (d > 0.0) or d > vision_range:
                continue
            z = cam_h + (c0 - v) / f * d
            if not (band_lo <= z < band_hi):
                continue
            pf = d
            pl = -d * xc
            if abs(pf - lf) < 0.01 and abs(pl - ll) < 0.01:
                continue
            lf, ll = pf, pl
            if n < K:
                out[n, 0] = pf
                out[n, 1] = pl
                n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _score(points, n, field, floor, fx0, fy0, res, x, y, th):
    """Sum over points of the bilinear log-likelihood field at pose (x, y, th); a point off
    the field scores `floor`."""
    H, W = field.shape
    c, s = math.cos(th), math.sin(th)
    total = 0.0
    for k in range(n):
        pf, pl = points[k, 0], points[k, 1]
        gx = (x + c * pf - s * pl - fx0) / res - 0.5
        gy = (y + s * pf + c * pl - fy0) / res - 0.5
        j = int(math.floor(gx))
        i = int(math.floor(gy))
        if i < 0 or j < 0 or i + 1 >= H or j + 1 >= W:
            total += floor
            continue
        a, b = gx - j, gy - i
        total += ((1 - a) * (1 - b) * field[i, j] + a * (1 - b) * field[i, j + 1]
                  + (1 - a) * b * field[i + 1, j] + a * b * field[i + 1, j + 1])
    return total


@numba.njit(cache=True, nogil=True)
def grid_search(points, n, field, floor, fx0, fy0, res, x, y, th, weight,
                sxy, sth, span_xy, span_th, steps):
    """Best (x, y, th) around the guess: weight x mean log-likelihood + log prior, on a
    ``(2 steps + 1)^3`` grid of half-widths (span_xy, span_th), then again on a grid 1/steps
    as wide around the winner. A point off the field scores `floor`."""
    bx, by, bth = x, y, th
    best = -1e300
    cx, cy, cth = x, y, th
    for level in range(2):
        hx = span_xy / (steps ** level)
        ht = span_th / (steps ** level)
        ox, oy, oth = cx, cy, cth
        for a in range(-steps, steps + 1):
            tth = oth + ht * a / steps
            for b in range(-steps, steps + 1):
                tx = ox + hx * b / steps
                for e in range(-steps, steps + 1):
                    ty = oy + hx * e / steps
                    lp = -0.5 * (((tx - x) ** 2 + (ty - y) ** 2) / (sxy * sxy)
                                 + ((tth - th) / sth) ** 2)
                    ll = _score(points, n, field, floor, fx0, fy0, res, tx, ty, tth)
                    v = weight * ll / n + lp
                    if v > best:
                        best = v
                        bx, by, bth = tx, ty, tth
        cx, cy, cth = bx, by, bth
    return bx, by, bth


@numba.njit(cache=True, nogil=True)
def stamp(points, n, field, fx0, fy0, res, x, y, th, sigma, hit, miss):
    """Raise the log-likelihood `field` to log(hit * g + miss), g a Gaussian of std `sigma`
    around each of the points placed at pose (x, y, th), out to 2.5 sigma (in place; the
    log is monotone, so the max of the logs is the log of the max)."""
    H, W = field.shape
    c, s = math.cos(th), math.sin(th)
    r = int(math.ceil(2.5 * sigma / res))
    inv = 0.5 / (sigma * sigma)
    for k in range(n):
        pf, pl = points[k, 0], points[k, 1]
        wx = x + c * pf - s * pl
        wy = y + s * pf + c * pl
        gj = int(math.floor((wx - fx0) / res))
        gi = int(math.floor((wy - fy0) / res))
        for i in range(max(gi - r, 0), min(gi + r + 1, H)):
            cy = fy0 + (i + 0.5) * res
            for j in range(max(gj - r, 0), min(gj + r + 1, W)):
                cx = fx0 + (j + 0.5) * res
                v = math.log(hit * math.exp(-((cx - wx) ** 2 + (cy - wy) ** 2) * inv) + miss)
                if v > field[i, j]:
                    field[i, j] = v


@dataclasses.dataclass
class ScanMatcher:
    """Pose estimator: refines odometry guesses against the robot's own earlier scans.

    Attributes:
      sigma: spread of each stamped point (m).
      hit, miss: a point scores log(hit * field + miss).
      weight: the scan's weight against the prior (points of one frame are far from
        independent, so their mean log-likelihood is scaled by this rather than summed).
      span_xy, span_th: search half-widths (m, rad), >= 3 std of the sensor's per-step noise.
      steps: grid points per half-width and level.
      min_points: fewer obstacle points than this: keep the guess.
    """

    sigma: float = 0.025
    hit: float = 0.9
    miss: float = 0.02
    weight: float = 30.0
    span_xy: float = 0.06
    span_th: float = math.radians(1.5)
    steps: int = 3
    min_points: int = 15

    def __post_init__(self):
        self._points = np.zeros((_MAX_POINTS, 2), np.float64)
        self.field = np.zeros((0, 0), np.float32)  # log-likelihood (up to ~30 MB: limits)
        self._origin = (0.0, 0.0)

    def reset(self, extent: tuple[float, float], origin: tuple[float, float]) -> None:
        """A blank field over a scene of `extent` (width, height) metres from `origin`."""
        w = int(math.ceil(extent[0] / FIELD_RES)) + 1
        h = int(math.ceil(extent[1] / FIELD_RES)) + 1
        self.field = np.full((h, w), math.log(self.miss), np.float32)
        self._origin = (float(origin[0]), float(origin[1]))

    def _scan(self, depth: np.ndarray) -> int:
        return scan_points(depth, DU_SCALE, CAMERA_HEIGHT, OBSTACLE_BAND[0], OBSTACLE_BAND[1],
                           VISION_RANGE_M, self._points)

    def _stamp(self, n: int, pose: tuple[float, float, float]) -> None:
        stamp(self._points, n, self.field, self._origin[0], self._origin[1], FIELD_RES,
              float(pose[0]), float(pose[1]), float(pose[2]), self.sigma, self.hit, self.miss)

    def _refine(self, n: int, guess: tuple[float, float, float],
                prior_std: tuple[float, float]) -> tuple[float, float, float]:
        if n < self.min_points or self.field.size == 0:
            return guess
        half = int(math.ceil((VISION_RANGE_M + self.span_xy) / FIELD_RES)) + 2
        H, W = self.field.shape
        ci = int(math.floor((guess[1] - self._origin[1]) / FIELD_RES))
        cj = int(math.floor((guess[0] - self._origin[0]) / FIELD_RES))
        i0, i1 = max(ci - half, 0), min(ci + half + 1, H)
        j0, j1 = max(cj - half, 0), min(cj + half + 1, W)
        if i1 - i0 < 2 or j1 - j0 < 2:
            return guess
        # the field starts at log(miss) and is only ever raised: that is its floor
        floor = float(np.float32(math.log(self.miss)))
        x, y, th = grid_search(
            self._points, n, self.field[i0:i1, j0:j1], floor,
            self._origin[0] + j0 * FIELD_RES, self._origin[1] + i0 * FIELD_RES, FIELD_RES,
            float(guess[0]), float(guess[1]), float(guess[2]), self.weight,
            max(float(prior_std[0]), 1e-4), max(float(prior_std[1]), 1e-5),
            self.span_xy, self.span_th, self.steps)
        th = (th + math.pi) % (2 * math.pi) - math.pi
        return float(x), float(y), float(th)

    def add(self, depth: np.ndarray, pose: tuple[float, float, float]) -> None:
        """Stamp the frame's points, seen from `pose`, into the field."""
        self._stamp(self._scan(depth), pose)

    def refine(self, depth: np.ndarray, guess: tuple[float, float, float],
               prior_std: tuple[float, float]) -> tuple[float, float, float]:
        """The pose near `guess` that best explains `depth` on the earlier frames.

        Args:
          depth: ``[S, S] float32`` z-depth (every DU_SCALE-th pixel is read).
          guess: (x, y, heading) from odometry.
          prior_std: (xy m, heading rad) std of this step's odometry error.
        """
        return self._refine(self._scan(depth), guess, prior_std)

    def update(self, depth: np.ndarray, guess: tuple[float, float, float],
               prior_std: tuple[float, float] | None) -> tuple[float, float, float]:
        """One step: `refine` (skipped with prior_std None: the first frame is the origin),
        then `add` the frame at the result, reading the frame once. -> the pose."""
        n = self._scan(depth)
        pose = guess if prior_std is None else self._refine(n, guess, prior_std)
        self._stamp(n, pose)
        return pose
