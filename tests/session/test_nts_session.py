"""The session with the real NTS agent (a tiny untrained config): tree, decode, checkpoints,
training."""

from __future__ import annotations

import time

import numpy as np
import pytest

from lab.session import Session, SessionError

nts = pytest.importorskip("lab.nts")

pytestmark = pytest.mark.slow

# The "small" preset's architecture (same number of stages), narrowed so that JIT and
# training take seconds.
_SMALL = nts.PRESETS["small"]
TINY = {
    "name": "small",
    "episodes": 2,
    "num_simulations": 4,
    "max_considered": 4,
    "warmup_decisions": 2,
    "hidden_channels": 8,
    "repr_channels": [8] * len(_SMALL.repr_channels),
    "dynamics_blocks": 1,
    "slam_channels": [8] * len(_SMALL.slam_channels),
    "head_channels": 4,
    "trajectories": 2,
    "samples_per_trajectory": 2,
    "unroll_steps": 1,  # a short unroll compiles the learner much faster
    "warm_start_steps": 0,
}


@pytest.fixture(scope="module")
def nts_session(tmp_path_factory):
    from lab.scenes import SMALL_SCENE

    agent = nts.make_agent(config=TINY, goals=10)
    s = Session(
        SMALL_SCENE, agent=agent, goals=10, seed=0, train_dir=tmp_path_factory.mktemp("runs")
    )
    s.step()  # compiles the search
    yield s
    s.close()


def test_step_keeps_the_tree_and_predicted_map(nts_session):
    s = nts_session
    out = s.step()
    snap = s.snapshot()
    tree = snap["tree"]
    n = TINY["num_simulations"] + 1
    assert set(tree) == {"parent", "action", "visits", "value", "q", "prior", "reward", "depth"}
    assert all(v.shape == (n,) for v in tree.values())
    assert tree["parent"][0] == -1 and tree["visits"][0] == TINY["num_simulations"] + 1
    m = snap["obs_map"].shape[-1]
    assert snap["predicted_map"].shape == (2, m, m)
    assert 0.0 <= snap["predicted_map"].min() and snap["predicted_map"].max() <= 1.0
    assert snap["weights"].shape == (100,) and snap["weights"].sum() == pytest.approx(1.0, abs=1e-4)
    assert snap["agent_action"] == out["agent_action"]


def test_hand_picked_goal_still_searches(nts_session):
    s = nts_session
    snap0 = s.snapshot()
    goal = int(np.flatnonzero(snap0["valid_goals"])[0])
    out = s.step(goal=goal)
    snap = s.snapshot()
    assert out["hand_picked"] and snap["goal_cell"] == goal
    assert (
        snap["tree"] is not None and snap["weights"] is not None
    )  # the agent's own search was kept


def test_decode_every_node(nts_session, same_snapshot):
    s = nts_session
    snap = s.snapshot()
    n = snap["tree"]["parent"].shape[0]
    m = snap["obs_map"].shape[-1]
    root = s.decode(0)
    np.testing.assert_allclose(
        root["map"], snap["predicted_map"], atol=1e-5
    )  # root = what the page shows
    for node in range(n):
        out = s.decode(node)
        assert out["map"].shape == (2, m, m) and out["pose"].shape == (3,)
    for bad in (-1, n, 1.5, "root"):
        before = s.snapshot()
        with pytest.raises(SessionError):
            s.decode(bad)
        same_snapshot(before, s.snapshot())


def test_checkpoint_round_trip_and_refusals(nts_session, tmp_path, same_snapshot):
    s = nts_session
    path = s.save(tmp_path / "agent.ckpt")
    assert path.is_file()
    s.load(path)
    s.step()
    corrupt = tmp_path / "corrupt.ckpt"
    data = path.read_bytes()
    corrupt.write_bytes(data[: len(data) // 2])  # truncated
    params = s.agent.params
    before = s.snapshot()
    with pytest.raises(SessionError, match="checkpoint"):
        s.load(corrupt)
    same_snapshot(before, s.snapshot())
    assert s.agent.params is params
    with pytest.raises(SessionError, match="folder"):
        s.save(tmp_path / "no" / "such" / "dir" / "x.ckpt")


def test_bad_training_configs_are_refused(nts_session):
    s = nts_session
    with pytest.raises(SessionError, match="config"):
        s.train.start("no-such-preset")
    with pytest.raises(SessionError, match="config"):
        s.train.start({"name": "small", "num_simulations": 0})
    with pytest.raises(SessionError, match="G="):
        s.train.start({"name": "small", "goals": 4})
    with pytest.raises(SessionError, match="not running"):
        s.train.pause()
    assert s.train.status()["state"] == "idle"


def wait_for(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def test_train_start_pause_resume_stop_while_acting(nts_session, tmp_path):
    from lab.scenes import SMALL_SCENE

    s = nts_session
    received = []
    deliver = s.train._on_params_cb
    s.train._on_params_cb = lambda params, cfg: (received.append(params), deliver(params, cfg))
    try:
        # short episodes: the first update waits for the first episode to end
        s.train.start(TINY, out_dir=tmp_path / "run", scenes=[SMALL_SCENE], max_steps=100)
        with pytest.raises(SessionError, match="already running"):
            s.train.start(TINY)
        wait_for(
            lambda: received or s.train.status()["state"] == "failed",
            600,
            "the first trained parameters",
        )
        st = s.train.status()
        assert st["state"] == "running", st["error"]
        assert st["history"], "metrics records arrive"
        # the session keeps acting, now with the trained parameters
        s.step()

        def leaf(p):
            return np.asarray(next(iter(next(iter(p.values())).values())))

        assert any(np.array_equal(leaf(s.agent.params), leaf(p)) for p in received)
        s.train.pause()
        wait_for(
            lambda: s.train.status()["trainer_state"] == "paused",
            60,
            "the trainer to reach its pause point",
        )
        n = len(received)
        s.step()  # acting while training is paused
        time.sleep(0.2)  # a window in which a paused trainer must send nothing
        assert len(received) == n  # paused: no new parameters
        s.train.resume()
        assert s.train.status()["state"] == "running"
        wait_for(lambda: s.train.status()["trainer_state"] == "running", 30, "the trainer to go on")
        st = s.train.stop()
        assert st["state"] in ("stopped", "finished")
        assert (tmp_path / "run" / "agent.ckpt").is_file()
        s.load(tmp_path / "run" / "agent.ckpt")  # what was trained can be acted with
        s.step()
    finally:
        s.train._on_params_cb = deliver
        if s.train.active:
            s.train.stop()
