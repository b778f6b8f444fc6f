"""Actuation and pose-sensor noise with the magnitudes ANS measured on a LoCoBot.

ANS samples Gaussian mixtures fitted to real robot motion; here each is one Gaussian with the
same mean and spread (``exploration-task.md``): forward moves ~N(0.2456 m, 3.5 mm) ahead and
~2 mm sideways; turns are ~11.2 deg (std 0.4 deg) with ~2 cm sideways drift; the pose sensor
adds a few mm (forward) to ~2 cm (turns) per step. The sensor pose is odometry: the previous
sensor pose plus the true relative motion plus sensor noise, so its error accumulates.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lab.sim.motion import FORWARD, TURN_LEFT, commanded_delta


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    """Per-action noise magnitudes (metres, radians)."""

    forward_mean: float = 0.2456
    forward_std: float = 0.0035
    forward_side_std: float = 0.002
    forward_turn_std: float = math.radians(0.3)
    turn_mean: float = math.radians(11.2)
    turn_std: float = math.radians(0.4)
    turn_side_std: float = 0.02
    turn_fwd_std: float = 0.005
    sensor_fwd_xy_std: float = 0.004
    sensor_fwd_turn_std: float = math.radians(0.2)
    sensor_turn_xy_std: float = 0.02
    sensor_turn_turn_std: float = math.radians(0.5)

    def actuation(self, action: int, rng: np.random.Generator) -> tuple[float, float, float]:
        """Robot-frame (forward, left, turn) actually executed for a commanded action."""
        commanded_delta(action)  # validates
        if action == FORWARD:
            return (
                rng.normal(self.forward_mean, self.forward_std),
                rng.normal(0.0, self.forward_side_std),
                rng.normal(0.0, self.forward_turn_std),
            )
        sign = 1.0 if action == TURN_LEFT else -1.0
        return (
            rng.normal(0.0, self.turn_fwd_std),
            rng.normal(0.0, self.turn_side_std),
            sign * rng.normal(self.turn_mean, self.turn_std),
        )

    def sensor_std(self, action: int) -> tuple[float, float]:
        """(xy m, heading rad) std of the pose sensor's error for one step of `action`."""
        if action == FORWARD:
            return self.sensor_fwd_xy_std, self.sensor_fwd_turn_std
        return self.sensor_turn_xy_std, self.sensor_turn_turn_std

    def sensor(self, action: int, rng: np.random.Generator) -> tuple[float, float, float]:
        """Robot-frame (forward, left, turn) error the pose sensor adds to the true motion."""
        s, st = self.sensor_std(action)
        return rng.normal(0.0, s), rng.normal(0.0, s), rng.normal(0.0, st)


def relative_motion(
    p0: tuple[float, float, float], p1: tuple[float, float, float]
) -> tuple[float, float, float]:
    """(forward, left, turn) of pose p1 seen from pose p0."""
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    c, s = math.cos(p0[2]), math.sin(p0[2])
    turn = (p1[2] - p0[2] + math.pi) % (2 * math.pi) - math.pi
    return c * dx + s * dy, -s * dx + c * dy, turn


def compose(
    p: tuple[float, float, float], d: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Pose p moved by a robot-frame (forward, left, turn) displacement (no collision)."""
    c, s = math.cos(p[2]), math.sin(p[2])
    th = (p[2] + d[2] + math.pi) % (2 * math.pi) - math.pi
    return p[0] + c * d[0] - s * d[1], p[1] + s * d[0] + c * d[1], th
