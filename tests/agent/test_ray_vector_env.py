"""`RayVectorEnv`: 2 Ray actors over 4 CartPole envs give exactly what one SAME_STEP
`SyncVectorEnv` gives (observations, rewards, ends, infos with autoreset's final_info and
final_obs, partial resets); an env that raises, a dead actor and envs that fail to build are
one line and leave this process running; close() is idempotent. `lab train --agent ans
--actors 2` trains through it.

One local loopback Ray runtime is shared by the module (its start is the cost); the env
actors and the CLI then use it as it is and leave it running.
"""

from __future__ import annotations

import json
import os
import signal
import time

import gymnasium as gym
import numpy as np
import pytest

from lab.agent.ray_runtime import RayStartError, connect
from lab.agent.ray_vector_env import RayVectorEnv, RayVectorEnvError, merge_infos, shares
from lab.cli import main

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.slow

SAME_STEP = gym.vector.AutoresetMode.SAME_STEP


class Tagged(gym.Wrapper):
    """CartPole with infos of every kind: a float every step, a string and an int array only
    when the episode ends (so final_info holds keys some envs do not report)."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.t = 0
        return obs, {**info, "seeded": kwargs.get("seed") is not None}

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        self.t += 1
        info = {**info, "x": float(obs[0])}
        if term or trunc:
            info.update(tag=f"ended at {self.t}", hist=np.array([self.t, int(action)]))
        return obs, reward, term, trunc, info


class Faulty(gym.Wrapper):
    """Raises inside its third step."""

    def reset(self, **kwargs):
        self.t = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        self.t += 1
        if self.t == 3:
            raise RuntimeError("boom\nsecond line")
        return self.env.step(action)


def tagged() -> gym.Env:
    return Tagged(gym.make("CartPole-v1"))


def faulty() -> gym.Env:
    return Faulty(gym.make("CartPole-v1"))


def unbuildable() -> gym.Env:
    raise ValueError("no such scene")


@pytest.fixture(scope="module")
def runtime():
    if ray.is_initialized():
        ray.shutdown()
    # the test module's envs travel by value: the workers need not import tests/
    ray.cloudpickle.register_pickle_by_value(__import__(__name__))
    assert connect(None, 2)  # what `--actors 2` without an address does
    yield
    ray.shutdown()


def assert_same(a, b, where="info"):
    """Equal results (tuples, dicts, arrays): same keys, arrays equal in dtype and value,
    object arrays element by element."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, tuple):  # a reset's or a step's result
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape, where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif a is None:
        assert b is None, where
    else:
        np.testing.assert_array_equal(a, b, err_msg=where, strict=True)


def _wait_dead(worker, timeout_s: float = 60.0) -> None:
    """Until Ray has seen the actor's process die (a kill is asynchronous)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            ray.get(worker.describe.remote(), timeout=timeout_s)
        except ray.exceptions.RayActorError:
            return
        time.sleep(0.1)
    raise AssertionError("the killed actor still answers")


def test_shares_are_contiguous_and_even():
    assert shares(4, 2) == [(0, 2), (2, 4)]
    assert shares(5, 3) == [(0, 2), (2, 4), (4, 5)]
    with pytest.raises(Exception, match="1 <= actors <= envs"):
        shares(2, 3)


def test_merge_fills_a_key_only_some_shares_report():
    merged = merge_infos([{"a": np.array([1, 2]), "_a": np.array([True, False])}, {}], [2, 3])
    assert_same(merged, {"a": np.array([1, 2, 0, 0, 0]),
                         "_a": np.array([True, False, False, False, False])})


def test_two_actors_match_one_sync_vector_env(runtime):
    fns = [tagged] * 4
    sync = gym.vector.SyncVectorEnv(fns, autoreset_mode=SAME_STEP)
    rv = RayVectorEnv(fns, 2)
    try:
        assert rv.num_envs == 4 and rv.shares == [(0, 2), (2, 4)]
        assert rv.observation_space == sync.observation_space
        assert rv.action_space == sync.action_space
        assert rv.metadata["autoreset_mode"] == SAME_STEP
        assert_same(sync.reset(seed=11), rv.reset(seed=11), "reset")
        rng = np.random.default_rng(0)
        ends = partial = 0
        for t in range(120):
            actions = rng.integers(0, 2, 4)
            want, got = sync.step(actions), rv.step(actions)
            assert_same(want, got, f"step {t}")
            done = want[2] | want[3]
            ends += int(done.sum())
            partial += int(done.any() and not done.all())
        assert ends >= 10 and partial >= 5  # autoresets, often in one share but not the other
        mask = np.array([False, False, True, False])  # one env of the second share
        assert_same(sync.reset(seed=[5, 6, 7, 8], options={"reset_mask": mask.copy()}),
                    rv.reset(seed=[5, 6, 7, 8], options={"reset_mask": mask.copy()}), "mask")
        actions = np.array([1, 0, 1, 0])
        assert_same(sync.step(actions), rv.step(actions), "after the partial reset")
    finally:
        sync.close()
        rv.close()


def test_faults_are_one_line_and_close_is_idempotent(runtime):
    rv = RayVectorEnv([tagged, tagged, tagged, faulty], 2)
    rv.reset(seed=0)
    rv.step(np.zeros(4, np.int64))
    rv.step(np.zeros(4, np.int64))
    with pytest.raises(RayVectorEnvError) as err:
        rv.step(np.zeros(4, np.int64))
    assert str(err.value) == ("Ray env actor 1 (envs 2..3) failed in step: "
                              "RuntimeError: second line")
    rv.reset(seed=1)  # the actor lives on: its envs start over
    os.kill(rv.pids[0], signal.SIGKILL)
    _wait_dead(rv._workers[0])
    with pytest.raises(RayVectorEnvError, match=r"^Ray env actor 0 \(envs 0..1\) died "
                                                r"during step$"):
        rv.step(np.zeros(4, np.int64))
    survivor = rv._workers[1]
    rv.close()
    rv.close()
    _wait_dead(survivor)  # close killed the live actor too
    assert rv.closed and ray.is_initialized()  # the fixture's runtime: left running
    with pytest.raises(RayVectorEnvError, match="after close"):
        rv.step(np.zeros(4, np.int64))
    with pytest.raises(RayStartError, match="^a Ray env actor failed to start: .*ValueError: "
                                            "no such scene$") as err:
        RayVectorEnv([tagged, unbuildable], 2)
    assert "\n" not in str(err.value)


ANS_TINY = ["--goals", "4", "--episodes", "1", "--set", "model.size=8",
            "--set", "model.window=16", "--set", "model.channels=(4,4,4)",
            "--set", "model.hidden=8", "--set", "train.num_envs=2", "--set", "train.rollout=2",
            "--set", "train.max_steps=50", "--set", "ppo.epochs=1", "--set", "ppo.minibatches=1"]


def test_lab_train_ans_with_two_actors(runtime, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--agent", "ans", "--actors", "2", "--out", str(out), *ANS_TINY]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["actors"] == 2 and summary["episodes"] >= 1 and summary["updates"] >= 1
    assert (out / "ans.ckpt").is_file()
    records = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    episodes = [r for r in records if r["kind"] == "episode"]
    assert episodes and episodes[0]["scene"] and 0 < episodes[0]["coverage_ratio"] <= 1
    assert ray.is_initialized()


@pytest.mark.parametrize("extra, msg", [
    (["--actors", "3"], "--actors 3 needs at least 3 envs"),
    (["--actors", "0"], "--actors must be in [1, 1024]"),
    (["--ray-address", "127.0.0.1:1"], "no Ray cluster reachable at 127.0.0.1:1"),
])
def test_ans_actor_refusals(tmp_path, capsys, extra, msg):
    out = tmp_path / "x"
    assert main(["train", "--agent", "ans", "--out", str(out), *ANS_TINY, *extra]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1, err
    assert not (out / "summary.json").exists()
