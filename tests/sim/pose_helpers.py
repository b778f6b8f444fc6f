"""Shared by the pose-estimator tests: a fixed noisy drive and a scan-shift measure."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from lab.sim import NoiseModel, Simulator
from lab.sim.motion import FORWARD, TURN_LEFT


def drive(scene, pose_estimator, seed: int,
          each_step: Callable[[Simulator], None] | None = None) -> tuple[float, float]:
    """Mean (estimate, odometry) position error over a fixed noisy action sequence:
    spinning in place half the time (turns carry most of the sensor's error), else driving."""
    sim = Simulator(scene, 128, NoiseModel(), np.random.default_rng(seed),
                    pose_estimator=pose_estimator)
    sim.reset((1.2, 1.5, 0.0))
    rng = np.random.default_rng(100 + seed)
    est, odo = [], []
    for t in range(240):
        action = TURN_LEFT if (t // 12) % 2 == 0 else int(rng.choice([FORWARD, FORWARD, TURN_LEFT]))
        sim.step_motion(action)
        tp = sim.true_pose
        est.append(math.hypot(sim.sensor_pose[0] - tp[0], sim.sensor_pose[1] - tp[1]))
        odo.append(math.hypot(sim.odometry_pose[0] - tp[0], sim.odometry_pose[1] - tp[1]))
        if each_step is not None:
            each_step(sim)
    return float(np.mean(est)), float(np.mean(odo))


def scan_shift(a, b) -> float:
    """RMS distance (m) between points of the view cone (1.5-3 m ahead) placed at poses a, b."""
    f, lat = np.meshgrid(np.linspace(1.5, 3.0, 4), np.linspace(-1.0, 1.0, 5))
    out = []
    for x, y, th in (a, b):
        c, s = math.cos(th), math.sin(th)
        out.append(np.stack([x + c * f - s * lat, y + s * f + c * lat]))
    return float(np.sqrt(((out[0] - out[1]) ** 2).sum(0).mean()))
