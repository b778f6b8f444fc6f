""""Go there": a clicked goal is followed over decisions until reached or given up; the run
loop can start the next episode by itself; the decision rate."""

from __future__ import annotations

import numpy as np
import pytest

from lab.session import SessionError
from lab.session.goto import MAX_DECISIONS, Target, follow
from lab.session.session import decision_rate
from tests.browser.helpers import wait_for


def test_follow_keeps_the_goal_on_the_way_and_drops_it_at_the_end():
    kept, note = follow(Target(7), "steps")
    assert kept == Target(7, 1) and note == "going to goal 7 (decision 1)"
    assert follow(kept, "reached") == (None, "reached goal 7 in 2 decision(s)")
    for reason in ("blocked", "stuck", "unreachable", "episode_end"):
        gone, note = follow(Target(7), reason)
        assert gone is None and note == f"gave up goal 7: {reason}"
    gone, note = follow(Target(7, MAX_DECISIONS - 1), "steps")
    assert gone is None and f"not reached in {MAX_DECISIONS} decisions" in note


def test_decision_rate_is_the_mean_of_the_intervals():
    assert decision_rate([]) is None and decision_rate([3.0]) is None
    assert decision_rate([0.0, 0.5, 1.0, 2.0]) == pytest.approx(1.5)


def far_cell(session, snap) -> int:
    """A reachable goal cell more than 3 m from the robot (one decision rarely gets there)."""
    valid = np.flatnonzero(snap["valid_goals"])
    dist = [np.hypot(*(np.array(session.cell_center(int(k))) - snap["pose"][:2])) for k in valid]
    return int(valid[int(np.argmax(dist))])


def test_a_goal_is_kept_over_decisions_until_reached(frontier_session):
    s = frontier_session
    snap = s.snapshot()
    goal = far_cell(s, snap)
    s.go_to(goal)
    assert s.summary()["target"] == goal
    chosen = []
    for _ in range(MAX_DECISIONS):
        s.step()  # no goal given: the kept one is driven to
        snap = s.snapshot()
        chosen.append(snap["goal_cell"])
        assert snap["hand_picked"]
        if snap["target"] is None:
            break
    assert set(chosen) == {goal} and len(chosen) >= 2  # followed over decisions, not for one
    summary = s.summary()
    assert summary["target"] is None and summary["target_note"].startswith(
        (f"reached goal {goal}", f"gave up goal {goal}"))
    s.step()  # the goal is gone: the agent chooses again
    assert not s.snapshot()["hand_picked"]


def test_abandon_and_refusals_keep_the_state(frontier_session):
    s = frontier_session
    with pytest.raises(SessionError, match="goal"):
        s.go_to(10**6)
    assert s.summary()["target"] is None
    s.go_to(5)
    s.go_to(None)
    assert s.summary()["target"] is None and s.summary()["target_note"] == "abandoned goal 5"
    s.go_to(5)
    s.reset()
    assert s.summary()["target"] is None  # a new episode forgets the trip


def test_the_run_loop_starts_the_next_episode_when_asked(lab_home):
    from lab.baselines import FrontierAgent
    from lab.session import Session

    with Session("studio", agent=FrontierAgent(10), env_kwargs={"max_steps": 50}, seed=4) as s:
        s.set_auto_next(True)
        s.run(speed=20.0)
        wait_for(lambda: s.summary()["seed"] >= 6, 120, "two episodes started by the loop")
        assert s.running
        s.pause()
        s.set_auto_next(False)
        s.run(speed=20.0)
        wait_for(lambda: not s.running, 120, "the loop's stop at the episode's end")
        assert s.summary()["done"] and s.summary()["seed"] >= 6
