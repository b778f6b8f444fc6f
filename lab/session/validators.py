"""Input coercion for the session API: every caller's value -> a checked Python value.

Each function returns the coerced value or raises `SessionError` with one line naming the
input; none has side effects, so a session calls them before it changes anything.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from lab.limits import MAX_GOALS, MAX_NAME_CHARS
from lab.session.errors import SessionError

MOTIONS = {"left": 0, "right": 1, "forward": 2, "a": 0, "d": 1, "w": 2}
MOTION_NAMES = ("left", "right", "forward")
MAX_SPEED = 20.0  # decisions per second of the run loop
MAX_SEED = 2**63 - 1  # JAX keys and NumPy seeds take a signed 64-bit integer
MAX_PATH_CHARS = 4096  # Linux PATH_MAX; longer names cannot be files
MAX_NUMBER_CHARS = 40  # a digit string longer than any int64 or float literal is not one
_INT_RE = re.compile(r"[+-]?[0-9]+")


def shown(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for one-line error messages."""
    if isinstance(value, int) and value.bit_length() > 128:
        return f"an integer of {value.bit_length()} bits"  # repr may refuse past 4300 digits
    text = repr(value[: limit + 1] if isinstance(value, (str, bytes)) else value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def shown_path(path: Any, limit: int = 80) -> str:
    """A path for a one-line message: whole when short, else ``...`` and its last `limit`
    characters (the file name is the part that tells one file from another)."""
    text = os.fspath(path) if isinstance(path, os.PathLike) else str(path)
    return repr(text if len(text) <= limit else "..." + text[-(limit - 3):])


def as_int(value: Any, what: str) -> int:
    """An integer (int, integral float, numpy integer or digit string); never a bool."""
    if isinstance(value, bool):
        raise SessionError(f"{what} must be an integer, got {shown(value)}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return int(value)
    if (
        isinstance(value, str)
        and len(value) <= MAX_NUMBER_CHARS
        and _INT_RE.fullmatch(value.strip())
    ):
        return int(value.strip())
    raise SessionError(f"{what} must be an integer, got {shown(value)}")


def as_float(value: Any, what: str) -> float:
    """A finite float (a number or a numeric string; never a bool)."""
    if isinstance(value, bool) or (isinstance(value, str) and len(value) > MAX_NUMBER_CHARS):
        raise SessionError(f"{what} must be a number, got {shown(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise SessionError(f"{what} must be a number, got {shown(value)}") from None
    if not np.isfinite(out):
        raise SessionError(f"{what} must be finite, got {shown(value)}")
    return out


def as_seed(value: Any) -> int:
    seed = as_int(value, "seed")
    if not 0 <= seed <= MAX_SEED:
        raise SessionError(f"seed must be in [0, 2**63 - 1], got {shown(seed)}")
    return seed


def as_path(value: Any, what: str) -> Path:
    """A file path (str or os.PathLike): non-empty, no NUL, at most MAX_PATH_CHARS."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str):
        raise SessionError(f"{what} must be a file path, got {type(value).__name__}")
    if not value.strip():
        raise SessionError(f"{what} is empty")
    if "\0" in value:
        raise SessionError(f"{what} {shown(value)} holds a NUL character")
    if len(value) > MAX_PATH_CHARS or any(len(p) > 255 for p in Path(value).parts):
        raise SessionError(f"{what} {shown(value)} is too long to be a file name")
    return Path(value)


def as_scene_ref(value: Any) -> str | os.PathLike:
    """A scene name or file path, unchanged once checked (a `Scene` is the caller's case)."""
    if not isinstance(value, (str, os.PathLike)):
        raise SessionError(f"scene must be a name, a path or a Scene, not {type(value).__name__}")
    as_path(value, "scene")
    return value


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
        raise SessionError(f"goal cell {shown(goal)} is out of range [0, {goals**2})")
    return goal


def as_motion(action: Any) -> int:
    """0/"left"/"a", 1/"right"/"d", 2/"forward"/"w" -> 0, 1, 2."""
    if isinstance(action, str):
        key = action.strip().lower()
        if key not in MOTIONS:
            raise SessionError(
                f"unknown motion {shown(action)}: use left/right/forward (a/d/w) or 0/1/2"
            )
        return MOTIONS[key]
    motion = as_int(action, "motion")
    if motion not in (0, 1, 2):
        raise SessionError(
            f"motion must be 0 (left), 1 (right) or 2 (forward), got {shown(motion)}"
        )
    return motion


def as_node(value: Any, n: int) -> int:
    """A node index of a tree of ``n`` nodes."""
    node = as_int(value, "node")
    if not 0 <= node < n:
        raise SessionError(f"node {shown(node)} is outside the last tree (0..{n - 1})")
    return node


def as_goals(value: Any) -> int:
    goals = as_int(value, "goals")
    if not 1 <= goals <= MAX_GOALS:
        raise SessionError(f"goals must be in [1, {MAX_GOALS}], got {shown(goals)}")
    return goals


def as_count(value: Any, what: str, most: int) -> int:
    """A count in [1, most]."""
    n = as_int(value, what)
    if not 1 <= n <= most:
        raise SessionError(f"{what} must be in [1, {most}], got {shown(n)}")
    return n


def as_name(value: Any, what: str) -> str:
    """A short name (an agent, a scene): a string of at most MAX_NAME_CHARS, or a path."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str):
        raise SessionError(f"{what} must be a name, got {type(value).__name__}")
    if len(value) > MAX_NAME_CHARS and os.sep not in value:
        raise SessionError(f"{what} {shown(value)} is longer than {MAX_NAME_CHARS} characters")
    as_path(value, what)  # no NUL, no part longer than a file name
    return value
