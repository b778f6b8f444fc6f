"""Scan-to-map matching recovers a known pose offset and bounds the odometry's drift."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import Camera, NoiseModel, Simulator
from lab.sim.motion import FORWARD, TURN_LEFT
from lab.sim.scanmatch import ScanMatcher

from .pose_helpers import drive, scan_shift

POSE = (1.0, 1.2, math.radians(45))  # facing a corner of the first room, 2-3 m away


def _depth(scene, pose):
    _, depth = Camera(scene, 128).render(pose, rgb=False)
    return depth.copy()


def _matcher(scene, depth=None, pose=None) -> ScanMatcher:
    m = ScanMatcher()
    m.reset((scene.shape[1] * scene.resolution, scene.shape[0] * scene.resolution),
            scene.origin)
    if depth is not None:
        m.add(depth, pose)
    return m


@pytest.mark.parametrize("offset", [(0.03, -0.02, 0.0), (-0.04, 0.03, 0.0),
                                    (0.0, 0.0, math.radians(1.0)),
                                    (0.02, 0.02, math.radians(-1.2))])
def test_recovers_an_offset_guess(rooms, offset):
    depth = _depth(rooms, POSE)
    guess = tuple(p + o for p, o in zip(POSE, offset))
    refined = _matcher(rooms, depth, POSE).refine(depth, guess,
                                                  prior_std=(0.02, math.radians(0.5)))
    # the prior pulls a little towards the guess; the scan's own points move much less
    assert scan_shift(refined, POSE) < 0.4 * scan_shift(guess, POSE)
    assert scan_shift(refined, POSE) < 0.02


def test_keeps_the_guess_without_earlier_scans(rooms):
    depth = _depth(rooms, POSE)
    guess = (POSE[0] + 0.03, POSE[1], POSE[2])
    assert _matcher(rooms).refine(depth, guess, prior_std=(0.02, 0.01)) == guess


def test_keeps_the_guess_without_obstacle_points(rooms):
    m = _matcher(rooms, _depth(rooms, POSE), POSE)
    blank = np.zeros((128, 128), np.float32)  # nothing in range
    guess = (POSE[0] + 0.03, POSE[1], POSE[2])
    assert m.refine(blank, guess, prior_std=(0.02, 0.01)) == guess


@pytest.mark.parametrize("seed", [0, 1])
def test_estimator_bounds_the_drift(closed_rooms, seed):
    est, odo = drive(closed_rooms, True, seed)
    assert est < 0.5 * odo, (est, odo)
    # without the estimator the robot's pose is the odometry itself
    est0, odo0 = drive(closed_rooms, False, seed)
    assert est0 == pytest.approx(odo0)


def test_estimator_is_off_without_noise(rooms):
    sim = Simulator(rooms, 128, None, pose_estimator=True)
    assert sim.matcher is None


def test_true_pose_estimator_maps_as_the_truth_does(rooms):
    """``pose_estimator="true"``, the bound a perfect estimator gives: under noise the robot's
    map is the true-pose map the coverage metric counts, while the odometry drifts."""
    est, odo = drive(rooms, "true", seed=3)
    assert est == 0.0 and odo > 0.05, (est, odo)
    sim = Simulator(rooms, 128, NoiseModel(), np.random.default_rng(3), pose_estimator="true")
    sim.reset((1.2, 1.5, 0.0))
    for _ in range(30):
        sim.step_motion(FORWARD if sim.steps % 3 else TURN_LEFT)
    assert np.array_equal(sim.mapper.explored, sim.truth.explored)
    assert np.array_equal(sim.mapper.obstacle, sim.truth.obstacle)
    with pytest.raises(ValueError, match="pose_estimator"):
        Simulator(rooms, 128, NoiseModel(), pose_estimator="perfect")
