"""The session trains ANS in the background (`Training.start(agent="ans")`) and acts with the
newest ANS parameters; an unknown agent or a bad ANS config is refused with nothing changed."""

from __future__ import annotations

import json
import time

import jax
import numpy as np
import pytest

from lab.baselines.ans import load_ans
from lab.baselines.ans.agent import ANSAgent
from lab.session import Session, SessionError
from lab.session.checkpoints import TRAINED
from tests.baselines.ans.helpers import TINY

# few envs, short episodes: the first update comes within seconds
TINY_RUN = {**TINY, "num_envs": 1, "rollout": 2, "max_steps": 50, "epochs": 1,
            "minibatches": 1, "episodes": 10_000}


@pytest.fixture
def session(tmp_path):
    from lab.baselines import FrontierAgent
    from lab.scenes import SMALL_SCENE

    s = Session(SMALL_SCENE, agent=FrontierAgent(4), goals=4, seed=0,
                train_dir=tmp_path / "runs")
    yield s
    s.close()


def wait_for(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        time.sleep(0.05)


def leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


def same_params(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(leaves(a), leaves(b), strict=True))


@pytest.mark.parametrize("start, msg", [
    (dict(agent="dqn"), "unknown agent to train 'dqn': choose nts or ans"),
    (dict(agent=None), "unknown agent to train None"),
    (dict(agent="ans", config="small"), "ANS has no training presets"),
    (dict(agent="ans", config={"size": 7}), "bad ANS training config"),
    (dict(agent="ans", config={"goals": 10, "size": 40}), "G=10 goal cells"),
    (dict(agent="ans", actors=2), "unknown setting 'actors'"),
])
def test_bad_starts_are_one_line_and_change_nothing(session, same_snapshot, start, msg):
    before, agent = session.snapshot(), session.agent
    with pytest.raises(SessionError) as e:
        session.train.start(**start)
    assert msg in str(e.value) and "\n" not in str(e.value)
    assert session.agent is agent and not session.train.active
    st = session.train.status()
    assert st["state"] == "idle" and st["agent"] is None
    same_snapshot(before, session.snapshot())


@pytest.mark.slow
def test_trains_ans_from_start_to_stop_and_acts_with_its_params(session, tmp_path):
    s, out = session, tmp_path / "run"
    received = []
    deliver = s.train._on_params_cb
    s.train._on_params_cb = lambda params, cfg: (received.append(params), deliver(params, cfg))
    try:
        st = s.train.start(TINY_RUN, agent="ans", out_dir=out)
        assert st["agent"] == "ans" and st["state"] == "running"
        wait_for(lambda: received or s.train.status()["state"] == "failed", 60,
                 "the first trained parameters")
        assert s.train.status()["state"] == "running", s.train.status()["error"]
        s.step()  # takes in the newest parameters: the frontier agent gives way to ANS
        assert isinstance(s.agent, ANSAgent) and s.summary()["agent_from"] == TRAINED
        assert any(same_params(s.agent.params, p) for p in received)
        s.train.pause()
        wait_for(lambda: s.train.status()["trainer_state"] == "paused", 30,
                 "the trainer to reach its pause point")
        n = len(received)
        s.step()  # acting while training is paused
        time.sleep(0.3)  # a paused trainer sends nothing
        assert len(received) == n
        s.train.resume()
        wait_for(lambda: len(received) > n, 60, "an update after resuming")
        st = s.train.stop()
        assert st["state"] == "stopped" and st["agent"] == "ans"
        assert st["param_rounds"] == len(received) and st["history"]
    finally:
        s.train._on_params_cb = deliver
        if s.train.active:
            s.train.stop()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] is True
    _, saved, _, _ = load_ans(out / "ans.ckpt")
    s.step()  # acts with the last trained parameters, which the stop saved
    assert isinstance(s.agent, ANSAgent) and same_params(s.agent.params, saved)
    assert same_params(saved, received[-1])
