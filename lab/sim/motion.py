"""Robot motion: the three actions, exact disk-vs-cell collision, optional actuation noise.

The robot is a disk of radius ROBOT_RADIUS; it may never overlap a solid (non-free) cell of the
scene grid. A move advances in 1 cm sub-steps up to the last sub-step where the disk is clear;
the rest of a blocked move then slides along the wall (the remaining displacement's x or y
part, whichever gets farther), as Habitat's sliding does. A move straight into a wall stays
short, so the planner sees a collision.
"""

from __future__ import annotations

import math

import numba
import numpy as np

TURN_LEFT, TURN_RIGHT, FORWARD = 0, 1, 2
TURN_ANGLE = math.radians(10.0)
FORWARD_STEP = 0.25  # metres
SUBSTEP = 0.01  # metres


@numba.njit(cache=True, nogil=True)
def disk_clear(solid, ox, oy, res, x, y, radius):
    """True when the disk at (x, y) overlaps no solid cell (outside the grid is solid).

    Args:
      solid: ``[H, W] bool`` cells the robot may not overlap.
    """
    H, W = solid.shape
    gx = (x - ox) / res
    gy = (y - oy) / res
    rc = radius / res
    j0 = int(math.floor(gx - rc))
    j1 = int(math.floor(gx + rc))
    i0 = int(math.floor(gy - rc))
    i1 = int(math.floor(gy + rc))
    r2 = rc * rc
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if 0 <= i < H and 0 <= j < W and not solid[i, j]:
                continue
            # nearest point of the cell square to the centre
            qx = min(max(gx, j), j + 1.0)
            qy = min(max(gy, i), i + 1.0)
            if (qx - gx) ** 2 + (qy - gy) ** 2 < r2:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def sweep(solid, ox, oy, res, x, y, dx, dy, radius, substep):
    """Move from (x, y) by (dx, dy), stopping before the disk first touches a solid cell.

    Returns:
      (x, y) reached.
    """
    dist = math.sqrt(dx * dx + dy * dy)
    n = max(1, int(math.ceil(dist / substep)))
    bx, by = x, y
    for k in range(1, n + 1):
        cx = x + dx * k / n
        cy = y + dy * k / n
        if not disk_clear(solid, ox, oy, res, cx, cy, radius):
            break
        bx, by = cx, cy
    return bx, by


def wrap_angle(a: float) -> float:
    """Heading in [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def commanded_delta(action: int) -> tuple[float, float, float]:
    """Noise-free (forward, sideways-left, turn) displacement of an action in the robot frame."""
    if action == TURN_LEFT:
        return 0.0, 0.0, TURN_ANGLE
    if action == TURN_RIGHT:
        return 0.0, 0.0, -TURN_ANGLE
    if action == FORWARD:
        return FORWARD_STEP, 0.0, 0.0
    raise ValueError(f"motion action must be 0 (left), 1 (right) or 2 (forward), got {action!r}")


def apply_motion(
    solid: np.ndarray,
    origin: tuple[float, float],
    res: float,
    pose: tuple[float, float, float],
    delta: tuple[float, float, float],
    radius: float,
) -> tuple[float, float, float]:
    """Apply a robot-frame displacement (forward, left, turn) with collision.

    The turn happens in place first (a disk turning in place never collides), then the
    translation is swept.

    Args:
      solid: ``[H, W] bool``.
      pose: (x, y, heading).
    Returns:
      the new (x, y, heading).
    """
    x, y, th = pose
    fwd, left, turn = delta
    th_mid = th + turn * 0.5  # drift happens during the turn
    dx = fwd * math.cos(th_mid) - left * math.sin(th_mid)
    dy = fwd * math.sin(th_mid) + left * math.cos(th_mid)
    if dx != 0.0 or dy != 0.0:
        ox, oy = origin
        bx, by = sweep(solid, ox, oy, res, x, y, dx, dy, radius, SUBSTEP)
        rx, ry = x + dx - bx, y + dy - by  # the blocked remainder
        if rx * rx + ry * ry > 1e-12:
            ax, ay = sweep(solid, ox, oy, res, bx, by, rx, 0.0, radius, SUBSTEP)
            cx, cy = sweep(solid, ox, oy, res, bx, by, 0.0, ry, radius, SUBSTEP)
            if abs(ax - bx) >= abs(cy - by):
                bx, by = ax, ay
            else:
                bx, by = cx, cy
        x, y = bx, by
    return float(x), float(y), wrap_angle(th + turn)
