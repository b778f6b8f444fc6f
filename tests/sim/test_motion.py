"""The robot never overlaps an obstacle; actions move and turn by their amounts."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lab.scenes import FREE, ROBOT_RADIUS
from lab.sim import FORWARD, TURN_LEFT, TURN_RIGHT, NoiseModel, apply_motion, disk_clear
from lab.sim.motion import commanded_delta


def _overlaps(solid: np.ndarray, origin, res, x, y, r) -> bool:
    """Brute force: does the disk overlap any solid cell square (or leave the grid)?"""
    rows, cols = np.nonzero(solid)
    x0 = origin[0] + cols * res
    y0 = origin[1] + rows * res
    qx = np.clip(x, x0, x0 + res)
    qy = np.clip(y, y0, y0 + res)
    h, w = solid.shape
    inside = (origin[0] + r <= x <= origin[0] + w * res - r) and (
        origin[1] + r <= y <= origin[1] + h * res - r
    )
    return bool(np.any((qx - x) ** 2 + (qy - y) ** 2 < r * r - 1e-12)) or not inside


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    actions=st.lists(
        st.sampled_from([TURN_LEFT, TURN_RIGHT, FORWARD, FORWARD, FORWARD]), min_size=1, max_size=60
    ),
    start=st.integers(0, 15),
    noisy=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_random_actions_never_enter_an_obstacle(rooms, actions, start, noisy, seed):
    solid = rooms.grid != FREE
    pose = tuple(float(v) for v in rooms.start_poses[start % len(rooms.start_poses)])
    noise = NoiseModel() if noisy else None
    rng = np.random.default_rng(seed)
    for a in actions:
        delta = noise.actuation(a, rng) if noise else commanded_delta(a)
        pose = apply_motion(solid, rooms.origin, rooms.resolution, pose, delta, ROBOT_RADIUS)
        assert disk_clear(
            solid,
            rooms.origin[0],
            rooms.origin[1],
            rooms.resolution,
            pose[0],
            pose[1],
            ROBOT_RADIUS,
        )
        assert not _overlaps(solid, rooms.origin, rooms.resolution, pose[0], pose[1], ROBOT_RADIUS)


def test_forward_and_turns_are_exact_without_noise(box):
    solid = box.grid != FREE
    p = apply_motion(
        solid, box.origin, box.resolution, (1.0, 2.0, 0.3), commanded_delta(FORWARD), ROBOT_RADIUS
    )
    assert abs(math.hypot(p[0] - 1.0, p[1] - 2.0) - 0.25) < 1e-9
    assert abs(math.atan2(p[1] - 2.0, p[0] - 1.0) - 0.3) < 1e-9 and abs(p[2] - 0.3) < 1e-12
    q = apply_motion(solid, box.origin, box.resolution, p, commanded_delta(TURN_LEFT), ROBOT_RADIUS)
    assert q[:2] == p[:2] and abs(q[2] - (0.3 + math.radians(10))) < 1e-12
    q = apply_motion(
        solid, box.origin, box.resolution, p, commanded_delta(TURN_RIGHT), ROBOT_RADIUS
    )
    assert abs(q[2] - (0.3 - math.radians(10))) < 1e-12


def test_blocked_move_stops_at_the_wall_and_slides(box):
    solid = box.grid != FREE
    # facing the +x wall (face at x = 4.1) from 4.15 - radius: no room to move
    p = apply_motion(
        solid, box.origin, box.resolution, (4.0, 2.0, 0.0), commanded_delta(FORWARD), ROBOT_RADIUS
    )
    assert 4.0 <= p[0] <= 4.1 - ROBOT_RADIUS + 1e-9 and p[1] == 2.0
    # at 45 degrees into the wall the robot slides along it (y grows)
    p = apply_motion(
        solid,
        box.origin,
        box.resolution,
        (3.95, 2.0, math.pi / 4),
        commanded_delta(FORWARD),
        ROBOT_RADIUS,
    )
    assert p[0] <= 4.1 - ROBOT_RADIUS + 1e-9 and p[1] > 2.0 + 0.15


def test_noise_model_magnitudes():
    rng = np.random.default_rng(0)
    n = NoiseModel()
    fwd = np.array([n.actuation(FORWARD, rng) for _ in range(2000)])
    assert abs(fwd[:, 0].mean() - 0.2456) < 1e-3 and abs(fwd[:, 0].std() - 0.0035) < 1e-3
    left = np.array([n.actuation(TURN_LEFT, rng) for _ in range(2000)])
    assert 11.0 < math.degrees(left[:, 2].mean()) < 11.4
    right = np.array([n.actuation(TURN_RIGHT, rng) for _ in range(2000)])
    assert -11.4 < math.degrees(right[:, 2].mean()) < -11.0
