"""fit: pause / resume / stop from another thread, resume from a checkpoint, CartPole learns."""

import json
import threading
import time

import gymnasium as gym
import numpy as np
import pytest

from lab.agent import (
    Learner,
    ModelConfig,
    MuZeroModel,
    SearchConfig,
    TrainConfig,
    TrainControl,
    fit,
    load_checkpoint,
    make_muzero_loss,
)
from lab.agent.flat_tasks import CONSISTENCY_WEIGHT


def _cartpole():
    return gym.make("CartPole-v1")


def _small(**kw) -> TrainConfig:
    base = dict(
        unroll_steps=2,
        td_steps=3,
        batch_size=8,
        num_envs=2,
        replay_ratio=0.5,
        warmup_env_steps=20,
        max_env_steps=10**6,
        eval_every=10**9,
        log_every=20,
    )
    base.update(kw)
    return TrainConfig(**base)


def _model() -> MuZeroModel:
    return MuZeroModel(
        ModelConfig(
            num_actions=2, latent_dim=8, hidden_sizes=(8,), value_support=5, reward_support=2
        ),
        SearchConfig(num_simulations=4),
    )


def _wait(pred, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
def test_pause_resume_stop_from_another_thread(tmp_path):
    control = TrainControl()
    seen_params = []
    result = {}
    model = _model()
    learner = Learner(model, _small())  # shared with the resumed run: no second compile
    thread = threading.Thread(
        target=lambda: result.update(
            r=fit(
                model,
                _cartpole,
                _small(),
                learner=learner,
                control=control,
                out_dir=tmp_path,
                progress=False,
                on_params=lambda p: seen_params.append(1),
            )
        )
    )
    thread.start()
    assert _wait(lambda: control.status()["updates"] > 2)
    control.pause()
    assert _wait(lambda: control.status()["state"] == "paused")
    frozen = control.status()["env_steps"]
    time.sleep(0.2)  # a window in which a paused loop must not move
    assert control.status()["env_steps"] == frozen and control.paused
    control.resume()
    assert _wait(lambda: control.status()["env_steps"] > frozen)
    assert control.status()["state"] == "running"
    # a training record (with the loss) is written every few updates: stop after one exists
    assert _wait(lambda: "loss" in control.status()["metrics"])
    control.stop()
    thread.join(timeout=60)
    assert not thread.is_alive()
    st = control.status()
    assert st["state"] == "stopped" and st["stopped"] and 0 < st["progress"] < 1
    assert seen_params and "loss" in st["metrics"]
    r = result["r"]
    assert r.env_steps == st["env_steps"] and r.env_steps < 10**6
    lines = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert lines and all("env_steps" in x for x in lines)
    ck = load_checkpoint(tmp_path / "last.npz")
    assert ck.counters["env_steps"] == r.env_steps and ck.config["train"]["num_envs"] == 2

    # Resume from the checkpoint: counters continue.
    r2 = fit(
        model,
        _cartpole,
        _small(max_env_steps=r.env_steps + 40),
        learner=learner,
        progress=False,
        resume=tmp_path / "last.npz",
    )
    assert r2.env_steps >= r.env_steps + 40 and r2.updates > r.updates


@pytest.mark.slow
def test_cartpole_beats_random_quickly():
    model = MuZeroModel(
        ModelConfig(
            num_actions=2,
            latent_dim=32,
            hidden_sizes=(32,),
            value_support=10,
            reward_support=3,
            discount=0.997,
        ),
        SearchConfig(num_simulations=16),
    )
    cfg = TrainConfig(
        unroll_steps=5,
        td_steps=50,
        batch_size=64,
        num_envs=8,
        replay_ratio=1.0,
        value_weight=0.5,
        reanalyse_fraction=0.5,
        warmup_env_steps=400,
        max_env_steps=2400,
        eval_every=2400,
        eval_episodes=8,
        learning_rate=3e-3,
        warmup_steps=100,
        decay_steps=2400,
        seed=0,
        temperature_schedule=((0.0, 1.0),),
    )
    r = fit(model, _cartpole, cfg, progress=False)
    random_mean = 22.0
    assert r.best_score > 3 * random_mean, r.history


def test_fit_sizes_an_auto_support_bound_to_the_task_rewards(tmp_path):
    """CartPole with rewards x50: fit measures |r| = 50 and fixes the bound before training;
    the checkpoint and the log record it."""
    from lab.agent.support import auto_bound

    def scaled():
        return gym.wrappers.TransformReward(gym.make("CartPole-v1"), lambda r: 50.0 * r)

    model = _model()
    assert model.config.support_bound is None  # the default: auto
    fit(model, scaled, _small(max_env_steps=40), out_dir=tmp_path, progress=False)
    assert model.config.support_bound == auto_bound(50.0, model.config.discount) > auto_bound(
        1.0, model.config.discount)
    ckpt = load_checkpoint(tmp_path / "last.npz")
    assert ckpt.config["model"]["support_bound"] == model.config.support_bound
    first = json.loads((tmp_path / "metrics.jsonl").read_text().splitlines()[0])
    assert first == {"env_steps": 0, "updates": 0, "reward_scale": 50.0,
                     "support_bound": model.config.support_bound, "returns_flat": False,
                     "consistency_weight": 0.0}


class _Timeout(gym.Env):
    """-1 a step, cut at 8 steps: a flat task, as Acrobot is to a random policy."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,))
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.x = 0, 0.0
        return np.array([0.0, 0.0], np.float32), {}

    def step(self, action):
        self.t += 1
        self.x += 0.1 if action else -0.1
        return np.array([self.x, self.t / 8], np.float32), -1.0, False, self.t >= 8, {}


def _train_record(path):
    ckpt = load_checkpoint(path / "last.npz")
    first = json.loads((path / "metrics.jsonl").read_text().splitlines()[0])
    return ckpt.config["train"], first


def test_fit_grounds_a_flat_task_with_the_consistency_loss(tmp_path):
    """The probe finds _Timeout flat: fit trains it with the consistency loss (the checkpoint
    and the first record say so); with the aids off, or a loss of its own, it does not.
    (CartPole's returns differ: the auto-bound test above.)"""
    fit(_model(), _Timeout, _small(max_env_steps=60), out_dir=tmp_path / "flat", progress=False)
    train, first = _train_record(tmp_path / "flat")
    assert train["consistency_weight"] == CONSISTENCY_WEIGHT
    assert first["returns_flat"] is True and first["consistency_weight"] == CONSISTENCY_WEIGHT
    fit(_model(), _Timeout, _small(max_env_steps=10, flat_task_aids=False),
        out_dir=tmp_path / "off", progress=False)
    assert _train_record(tmp_path / "off")[0]["consistency_weight"] == 0.0
    model, cfg = _model(), _small(max_env_steps=10)  # no update: the config is the point
    fit(model, _Timeout, cfg, loss_fn=make_muzero_loss(model, cfg), out_dir=tmp_path / "own",
        progress=False)
    assert _train_record(tmp_path / "own")[0]["consistency_weight"] == 0.0


