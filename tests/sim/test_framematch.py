"""The frame-to-frame cost volume peaks at the true relative motion; its matcher's contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.sim import Camera, NoiseModel, Simulator
from lab.sim.framematch import FrameMatcher, argmax_readout, offsets
from lab.sim.noise import compose

from .pose_helpers import scan_shift

POSE = (1.0, 1.2, math.radians(45))  # facing a corner of the first room, 2-3 m away
STD = (0.02, math.radians(0.5))  # a turn's sensor noise (xy m, heading rad)


def _depth(scene, pose):
    _, depth = Camera(scene, 128).render(pose, rgb=False)
    return depth.copy()


@pytest.mark.parametrize("offset", [(0.03, -0.02, math.radians(0.8)),
                                    (-0.04, 0.03, 0.0), (0.02, 0.0, math.radians(-1.0))])
def test_argmax_readout_recovers_an_offset_reading(rooms, offset):
    # (a heading error and a sideways one that nearly cancel in the view are left out: frame
    # to frame they are ambiguous, which is what the learned readout is for)
    motion = (0.0, 0.0, math.radians(11.0))  # a turn, as the robot makes most
    after = compose(POSE, motion)
    guess = compose(POSE, tuple(m + o for m, o in zip(motion, offset)))
    m = FrameMatcher(readout=argmax_readout(3.0))
    m.reset((0.0, 0.0), (0.0, 0.0))
    assert m.update(_depth(rooms, POSE), POSE, None) == POSE  # the first frame is the origin
    got = m.update(_depth(rooms, after), guess, STD)
    assert scan_shift(got, after) < 0.5 * scan_shift(guess, after), (got, guess, after)


def test_volume_peaks_at_the_true_motion(rooms):
    motion = (0.25, 0.0, 0.0)
    after = compose(POSE, motion)
    m = FrameMatcher(size=7)
    m.update(_depth(rooms, POSE), POSE, None)
    seen = []
    m.on_volume = lambda v, f, s: seen.append(v)
    m.update(_depth(rooms, after), after, STD)  # read exactly: the centre is the truth
    (vol,) = seen
    assert vol.shape == (7, 7, 7)
    assert np.unravel_index(int(np.argmax(vol)), vol.shape) == (3, 3, 3)
    assert offsets(7, 3.0)[3] == 0.0


def test_keeps_the_guess_without_a_readout_or_points(rooms):
    after = compose(POSE, (0.0, 0.0, math.radians(11.0)))
    guess = (after[0] + 0.03, after[1], after[2])
    m = FrameMatcher(readout=None)
    m.update(_depth(rooms, POSE), POSE, None)
    assert m.update(_depth(rooms, after), guess, STD) == guess
    m = FrameMatcher(readout=argmax_readout(3.0))
    m.update(_depth(rooms, POSE), POSE, None)
    blank = np.zeros((128, 128), np.float32)  # nothing in range
    assert m.update(blank, guess, STD) == guess


def test_a_readout_is_clipped_to_the_volume(rooms):
    after = compose(POSE, (0.0, 0.0, math.radians(11.0)))
    m = FrameMatcher(readout=lambda v, f: np.array([np.nan, 1e9, -1e9]), span=3.0)
    m.update(_depth(rooms, POSE), POSE, None)
    got = m.update(_depth(rooms, after), after, STD)
    # nan -> 0 heading change, the others at most 3 std of the noise
    assert abs(got[2] - after[2]) < 1e-9
    assert math.hypot(got[0] - after[0], got[1] - after[1]) <= 3 * STD[0] * math.sqrt(2) + 1e-9


def test_simulator_takes_an_estimator_factory(rooms):
    made = []

    def factory():
        made.append(FrameMatcher(readout=argmax_readout(3.0)))
        return made[-1]

    sim = Simulator(rooms, 128, NoiseModel(), np.random.default_rng(0), pose_estimator=factory)
    sim.reset((1.2, 1.5, 0.0))
    assert sim.matcher is made[0]
    assert Simulator(rooms, 128, None, pose_estimator=factory).matcher is None  # no noise
    with pytest.raises(ValueError, match="size"):
        FrameMatcher(size=1)
