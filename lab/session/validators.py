"""Input coercion for the session API: every caller's value -> a checked Python value.

Each function returns the coerced value or raises `SessionError` with one line naming the
input; none has side effects, so a session calls them before it changes anything.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lab.session.errors import SessionError

MOTIONS = {"left": 0, "right": 1, "forward": 2, "a": 0, "d": 1, "w": 2}
MOTION_NAMES = ("left", "right", "forward")
MAX_SPEED = 20.0  # decisions per second of the run loop


def as_int(value: Any, what: str) -> int:
    """An integer (int, integral float, numpy integer or digit string); never a bool."""
    if isinstance(value, bool):
        raise SessionError(f"{what} must be an integer, got {value!r}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return int(value)
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value.strip())
    raise SessionError(f"{what} must be an integer, got {value!r}")


def as_float(value: Any, what: str) -> float:
    """A finite float."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise SessionError(f"{what} must be a number, got {value!r}") from None
    if not np.isfinite(out):
        raise SessionError(f"{what} must be finite, got {value!r}")
    return out


def as_seed(value: Any) -> int:
    seed = as_int(value, "seed")
    if seed < 0:
        raise SessionError(f"seed must be >= 0, got {seed}")
    return seed


def as_speed(value: Any) -> float:
    """Decisions per second in (0, MAX_SPEED]."""
    speed = as_float(value, "speed")
    if not 0 < speed <= MAX_SPEED:
        raise SessionError(
            f"speed must be in (0, {MAX_SPEED:g}] decisions per second, got {speed:g}"
        )
    return speed


def as_goal(value: Any, goals: int) -> int:
    """A goal cell in [0, G*G)."""
    goal = as_int(value, "goal")
    if not 0 <= goal < goals**2:
        raise SessionError(f"goal cell {goal} is out of range [0, {goals**2})")
    return goal


def as_motion(action: Any) -> int:
    """0/"left"/"a", 1/"right"/"d", 2/"forward"/"w" -> 0, 1, 2."""
    if isinstance(action, str):
        key = action.strip().lower()
        if key not in MOTIONS:
            raise SessionError(
                f"unknown motion {action!r}: use left/right/forward (a/d/w) or 0/1/2"
            )
        return MOTIONS[key]
    motion = as_int(action, "motion")
    if motion not in (0, 1, 2):
        raise SessionError(f"motion must be 0 (left), 1 (right) or 2 (forward), got {motion}")
    return motion


def as_node(value: Any, n: int) -> int:
    """A node index of a tree of ``n`` nodes."""
    node = as_int(value, "node")
    if not 0 <= node < n:
        raise SessionError(f"node {node} is outside the last tree (0..{n - 1})")
    return node


def as_goals(value: Any) -> int:
    goals = as_int(value, "goals")
    if goals < 1:
        raise SessionError(f"goals must be >= 1, got {goals}")
    return goals
