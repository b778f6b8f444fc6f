"""The session API refuses nonsense with one SessionError line and changes nothing: names too
long for the file system, agents that answer with no goal cell, counts that are not counts."""

from __future__ import annotations

import numpy as np
import pytest

from lab.baselines import FrontierAgent
from lab.env.agent import Decision
from lab.session import Session, SessionError


class _Answers:
    """An agent whose every decision is `action`."""

    def __init__(self, action):
        self.name, self.goals, self.action = "answers", 10, action

    def reset(self, obs, info, seed=None):
        pass

    def act(self, obs, info):
        return Decision(action=self.action)


@pytest.fixture
def session(tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path))
    with Session("studio", agent=FrontierAgent(10), seed=0, env_kwargs={"max_steps": 100}) as s:
        yield s


def test_a_race_agent_name_too_long_for_a_file_is_refused(session):
    with pytest.raises(SessionError, match="longer than 128 characters"):
        session.start_race(["frontier", "x" * 10_000])
    with pytest.raises(SessionError, match="too long to be a file name"):
        session.start_race(["frontier", "/tmp/" + "y" * 300 + ".ckpt"])
    assert session.race is None


@pytest.mark.parametrize("action", ["x", float("nan"), 1.5, None, 10**30, -1, 100])
def test_an_agent_that_answers_no_goal_cell_changes_nothing(action, tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path))
    with Session("studio", agent=_Answers(action), seed=0, env_kwargs={"max_steps": 100}) as s:
        before = s.summary()
        with pytest.raises(SessionError, match="answers"):
            s.step()
        after = s.summary()
        assert (after["decisions"], after["steps"]) == (before["decisions"], before["steps"])
    with Session("studio", agent=_Answers(np.int64(3)), seed=0,
                 env_kwargs={"max_steps": 100}) as s:
        s.step()  # a numpy integer is a goal cell
        assert s.summary()["decisions"] == 1


def test_run_to_end_takes_a_count(session):
    race = session.start_race(["frontier", "random"])
    for bad in ("x", 0, -3, 1.5, 10**12):
        with pytest.raises(SessionError, match="max_ticks"):
            race.run_to_end(max_ticks=bad)
    assert race.run_to_end(max_ticks=2)["agents"][0]["decisions"] <= 2
