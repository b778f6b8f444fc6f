"""Bad values for the session API: one short SessionError line each, and nothing changes."""

from __future__ import annotations

import pytest

from lab.session import SessionError
from lab.session.validators import as_float, as_int, as_seed, shown

BAD_CALLS = [
    ("goal --5", lambda s: s.step(goal="--5")),
    ("goal 5-", lambda s: s.step(goal="5-")),
    ("goal of 5000 digits", lambda s: s.step(goal="9" * 5000)),
    ("goal 10**5000", lambda s: s.step(goal=10**5000)),
    ("seed 2**63", lambda s: s.reset(seed=2**63)),
    ("seed 10**5000", lambda s: s.reset(seed=10**5000)),
    ("seed text", lambda s: s.reset(seed="--1")),
    ("scene of 10000 chars", lambda s: s.reset(scene="x" * 10000)),
    ("scene with NUL", lambda s: s.reset(scene="a\0b")),
    ("scene a number", lambda s: s.reset(scene=12)),
    ("x a letter", lambda s: s.goal_of_xy("a", 0)),
    ("y None", lambda s: s.goal_of_xy(0, None)),
    ("x inf", lambda s: s.goal_of_xy(float("inf"), 0)),
    ("x a bool", lambda s: s.goal_of_xy(True, 0)),
    ("save None", lambda s: s.save(None)),
    ("save empty", lambda s: s.save("")),
    ("load None", lambda s: s.load(None)),
    ("load a huge name", lambda s: s.load("y" * 10000)),
    ("cell --1", lambda s: s.cell_center("--1")),
]


@pytest.mark.parametrize("name,call", BAD_CALLS, ids=[b[0] for b in BAD_CALLS])
def test_bad_value_is_one_short_line_and_changes_nothing(
    frontier_session, name, call, same_snapshot
):
    s = frontier_session
    before = s.snapshot()
    with pytest.raises(SessionError) as info:
        call(s)
    message = str(info.value)
    assert message and "\n" not in message and len(message) < 200, message
    same_snapshot(before, s.snapshot())


def test_edge_values_that_are_fine(frontier_session):
    s = frontier_session
    assert s.reset(seed=2**63 - 1)["seed"] == 2**63 - 1
    assert s.reset(seed=" 7 ")["seed"] == 7
    x, y = s.cell_center("+3")
    assert s.goal_of_xy(str(x), y) == 3


def test_coercions():
    assert as_int("-12", "n") == -12 and as_int("+4", "n") == 4 and as_int(3.0, "n") == 3
    for bad in ("--5", "-", "", "1e3", "٣", True, 2.5, None, "9" * 41):
        with pytest.raises(SessionError, match="must be an integer"):
            as_int(bad, "n")
    assert as_float("2.5", "x") == 2.5
    for bad in ("a", None, True, "nan", 10**400, "1" * 41):
        with pytest.raises(SessionError, match="x must be"):
            as_float(bad, "x")
    with pytest.raises(SessionError, match=r"\[0, 2\*\*63 - 1\]"):
        as_seed(-1)
    assert shown("x" * 10000) == "'" + "x" * 56 + "..."
    assert shown(10**5000) == f"an integer of {(10**5000).bit_length()} bits"
