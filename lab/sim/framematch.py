"""Frame-to-frame pose estimation: ANS's pose-estimator task, with a pluggable readout.

ANS corrects each step's odometry with a network that compares the two consecutive egocentric
projections. Here the comparison is a cost volume: the current frame's obstacle-band points
(`lab.sim.scanmatch.scan_points`) are scored against a likelihood field of the previous
frame's points, at a ``K x K x K`` grid of candidate relative motions around the odometry's
reading, spaced in units of this step's sensor noise (heading, forward, left). A *readout*
turns the volume into the correction, in the same units:

- `argmax_readout`: the best candidate plus the Gaussian prior of the sensor noise (the
  hand-written counterpart, for comparison);
- a learned one (`lab.nts.pose_net`), trained on simulator rollouts against the true motion.

Unlike `lab.sim.scanmatch.ScanMatcher`, nothing is kept beyond the previous frame: the error
of each step's estimate is independent of the map, so it accumulates as a random walk, like
the odometry's but smaller where the readout beats the sensor.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numba
import numpy as np

from lab.scenes.scene import CAMERA_HEIGHT, OBSTACLE_BAND
from lab.sim.mapping import DU_SCALE, VISION_RANGE_M
from lab.sim.noise import compose, relative_motion
from lab.sim.scanmatch import _MAX_POINTS, FIELD_RES, _score, scan_points, stamp

# the previous frame's field, in its robot frame (forward x, left y; 90 deg field of view)
_FIELD_X0, _FIELD_Y0 = -0.5, -VISION_RANGE_M - 0.3
_FIELD_W = math.ceil((VISION_RANGE_M + 1.0) / FIELD_RES)
_FIELD_H = math.ceil((2 * VISION_RANGE_M + 0.6) / FIELD_RES)

# (volume [K, K, K], features [F]) -> (turn, forward, left) correction in sensor-noise units
Readout = Callable[[np.ndarray, np.ndarray], np.ndarray]
# beside the volume: the step's kind (its heading noise above 0.3 deg: a turn under ANS's
# noise) and both frames' point counts over the most that are kept
FEATURES = ("turning", "points_now", "points_before")


@numba.njit(cache=True, nogil=True)
def cost_volume(points, n, field, floor, rel_x, rel_y, rel_th, sxy, sth, span, out):
    """Mean log-likelihood of the current frame's `points` [:n] (robot frame) placed at every
    candidate relative motion: ``out[a, b, e]`` for heading ``rel_th + sth * u[a]``, forward
    ``rel_x + sxy * u[b]`` and left ``rel_y + sxy * u[e]``, ``u = linspace(-span, span, K)``."""
    K = out.shape[0]
    for a in range(K):
        ua = -span + 2.0 * span * a / (K - 1)
        for b in range(K):
            ub = -span + 2.0 * span * b / (K - 1)
            for e in range(K):
                ue = -span + 2.0 * span * e / (K - 1)
                out[a, b, e] = _score(points, n, field, floor, _FIELD_X0, _FIELD_Y0, FIELD_RES,
                                      rel_x + sxy * ub, rel_y + sxy * ue,
                                      rel_th + sth * ua) / n


def offsets(size: int, span: float) -> np.ndarray:
    """``[K]`` candidate offsets of the volume, in sensor-noise units."""
    return np.linspace(-span, span, size)


def argmax_readout(span: float, weight: float = 30.0) -> Readout:
    """Best candidate of ``weight x volume + log prior`` (the scan matcher's rule)."""

    def readout(volume: np.ndarray, features: np.ndarray) -> np.ndarray:
        u = offsets(volume.shape[0], span)
        prior = -0.5 * (u[:, None, None] ** 2 + u[None, :, None] ** 2 + u[None, None, :] ** 2)
        a, b, e = np.unravel_index(int(np.argmax(weight * volume + prior)), volume.shape)
        return np.array([u[a], u[b], u[e]])

    return readout


@dataclasses.dataclass
class FrameMatcher:
    """Pose estimator: odometry corrected step by step from the frame-to-frame cost volume.

    The simulator's estimator protocol (`update(depth, guess, prior_std) -> pose`, `reset`).

    Attributes:
      readout: turns a volume into a correction (sensor-noise units); None keeps the guess.
      size: candidates per axis (K).
      span: the outermost candidate, in sensor-noise standard deviations.
      sigma, hit, miss: the previous frame's likelihood field (as `ScanMatcher`).
      min_points: fewer points than this in either frame: keep the guess.
      on_volume: called as ``on_volume(volume, features, prior_std)`` at every matched step
        (data collection for the learned readout).
    """

    readout: Readout | None = None
    size: int = 9
    span: float = 3.0
    sigma: float = 0.02
    hit: float = 0.9
    miss: float = 0.02
    min_points: int = 15
    on_volume: Callable[[np.ndarray, np.ndarray, tuple[float, float]], None] | None = None

    def __post_init__(self):
        if self.size < 2 or self.span <= 0:
            raise ValueError(f"FrameMatcher needs size >= 2 and span > 0, got {self.size}, "
                             f"{self.span}")
        self._points = np.zeros((_MAX_POINTS, 2), np.float64)
        self._field = np.zeros((_FIELD_H, _FIELD_W), np.float32)
        self._volume = np.zeros((self.size,) * 3, np.float64)
        self._prev: tuple[float, float, float] | None = None
        self._prev_n = 0

    def reset(self, extent: tuple[float, float], origin: tuple[float, float]) -> None:
        """A new episode (the scene's extent and origin are not needed frame to frame)."""
        self._prev, self._prev_n = None, 0

    def _keep(self, n: int, pose: tuple[float, float, float]) -> None:
        self._field.fill(math.log(self.miss))
        stamp(self._points, n, self._field, _FIELD_X0, _FIELD_Y0, FIELD_RES, 0.0, 0.0, 0.0,
              self.sigma, self.hit, self.miss)
        self._prev, self._prev_n = pose, n

    def volume(self, n: int, rel: tuple[float, float, float],
               prior_std: tuple[float, float]) -> np.ndarray:
        """``[K, K, K]`` cost volume of the current points [:n] around relative motion `rel`."""
        cost_volume(self._points, n, self._field, float(np.float32(math.log(self.miss))),
                    float(rel[0]), float(rel[1]), float(rel[2]),
                    max(float(prior_std[0]), 1e-4), max(float(prior_std[1]), 1e-5),
                    self.span, self._volume)
        return self._volume.copy()

    def update(self, depth: np.ndarray, guess: tuple[float, float, float],
               prior_std: tuple[float, float] | None) -> tuple[float, float, float]:
        """One step: the pose of this frame. `guess` is the previous estimate moved by the
        odometry's reading; `prior_std` (xy m, heading rad) its noise (None: first frame)."""
        n = scan_points(depth, DU_SCALE, CAMERA_HEIGHT, OBSTACLE_BAND[0], OBSTACLE_BAND[1],
                        VISION_RANGE_M, self._points)
        pose = tuple(float(v) for v in guess)
        wanted = self.readout is not None or self.on_volume is not None
        if (wanted and prior_std is not None and self._prev is not None
                and n >= self.min_points and self._prev_n >= self.min_points):
            rel = relative_motion(self._prev, pose)
            vol = self.volume(n, rel, prior_std)
            feats = np.array([float(prior_std[1] > math.radians(0.3)), n / _MAX_POINTS,
                              self._prev_n / _MAX_POINTS])
            if self.on_volume is not None:
                self.on_volume(vol, feats, (float(prior_std[0]), float(prior_std[1])))
            if self.readout is not None:
                du = np.asarray(self.readout(vol, feats), np.float64)
                du = np.clip(np.nan_to_num(du), -self.span, self.span)
                sxy, sth = float(prior_std[0]), float(prior_std[1])
                pose = compose(self._prev, (rel[0] + sxy * du[1], rel[1] + sxy * du[2],
                                            rel[2] + sth * du[0]))
        self._keep(n, pose)
        return pose
