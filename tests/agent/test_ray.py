"""lab.agent on Ray: two actors train CartPole through `fit`, a SIGKILLed actor is restarted
and training goes on, pause/resume holds the actors, bad addresses fail in seconds.

One local loopback Ray runtime is shared by the module (its start is the cost); RayActing
then uses it as it is and leaves it running.
"""

from __future__ import annotations

import functools
import os
import signal
import threading
import time

import gymnasium as gym
import numpy as np
import pytest

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, TrainControl, fit
from lab.agent.actor import make_vector_env
from lab.agent.ray_acting import ActorRecipe, RayActing
from lab.agent.ray_runtime import LOOPBACK_ENV, RayStartError, check_reachable, connect

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.slow

CARTPOLE = functools.partial(gym.make, "CartPole-v1")


def _model() -> MuZeroModel:
    return MuZeroModel(ModelConfig(num_actions=2, latent_dim=16, hidden_sizes=(32,)),
                       SearchConfig(num_simulations=4))


def _config(steps: int = 400, **kw) -> TrainConfig:
    base = {"max_env_steps": steps, "num_envs": 4, "batch_size": 16, "warmup_env_steps": 64,
            "replay_ratio": 0.5,
            "eval_every": 10**9, "log_every": 10**9, "log_every_updates": 5, "seed": 3}
    base.update(kw)
    return TrainConfig(**base)


@pytest.fixture(scope="module")
def runtime():
    if ray.is_initialized():
        ray.shutdown()
    assert connect(None, 2)  # what `--actors 2` without an address does
    assert os.environ[LOOPBACK_ENV] == "0"
    assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
    yield
    ray.shutdown()


def _acting(model, cfg, **kw) -> RayActing:
    recipe = ActorRecipe(model, functools.partial(make_vector_env, CARTPOLE), seed=cfg.seed)
    return RayActing(recipe, 2, cfg.num_envs, **kw)


def test_two_actors_train_cartpole_through_fit(runtime, tmp_path):
    records = []
    result = fit(_model(), CARTPOLE, _config(), actors=2, out_dir=tmp_path, progress=False,
                 on_metrics=records.append)
    assert result.env_steps >= 400 and result.updates > 10
    losses = [r["loss"] for r in records if r.get("kind") == "update"]
    assert losses and np.all(np.isfinite(losses))
    assert (tmp_path / "last.npz").is_file()
    assert ray.is_initialized()  # the fixture's runtime: used, not shut down


def test_killed_actor_is_restarted_and_training_goes_on(runtime):
    model, cfg = _model(), _config(steps=20_000)
    acting = _acting(model, cfg, max_restarts=2)
    control = TrainControl()
    victim = acting.workers_info[0]["pid"]
    at_kill: list[int] = []

    def on_metrics(record):  # kill actor 0 at the first update; stop once it is back
        if record.get("kind") != "update":
            return
        if not at_kill:
            at_kill.append(record["updates"])
            os.kill(victim, signal.SIGKILL)
        elif acting.restarts[0] and record["updates"] > at_kill[0] + 20:
            control.stop()

    result = fit(model, CARTPOLE, cfg, acting=acting, control=control, progress=False,
                 on_metrics=on_metrics)
    assert at_kill and control.stopped, "the restarted actor never came back"
    assert acting.restarts == [1, 0] and acting.lost_chunks >= 1, acting.info()
    assert result.updates > at_kill[0] + 20


def test_pause_holds_the_actors_and_resume_finishes(runtime):
    model, cfg = _model(), _config(steps=600)
    control = TrainControl()
    acting = _acting(model, cfg)
    out: dict = {}
    worker = threading.Thread(target=lambda: out.update(r=fit(
        model, CARTPOLE, cfg, acting=acting, control=control, progress=False)))
    worker.start()
    deadline = time.monotonic() + 240
    while control.status()["updates"] == 0 and time.monotonic() < deadline:
        time.sleep(0.1)
    control.pause()
    # the round in progress ends and the loop waits at its gate; queued chunks wait in the
    # object store
    deadline = time.monotonic() + 120
    while control.status()["state"] != "paused" and time.monotonic() < deadline:
        time.sleep(0.05)
    held = control.status()
    time.sleep(0.5)  # a window in which a paused loop must not move
    assert control.status()["env_steps"] == held["env_steps"]
    assert control.status()["state"] == "paused"
    control.resume()
    worker.join(timeout=300)
    assert not worker.is_alive()
    assert out["r"].env_steps >= 600 and control.status()["state"] == "finished"


@pytest.mark.timeout(60)  # a probe that waited on Ray's own connect retries would hang here
def test_an_unreachable_address_is_one_clear_error():
    with pytest.raises(RayStartError, match="no Ray cluster reachable at 127.0.0.1:1"):
        check_reachable("127.0.0.1:1")
    with pytest.raises(RayStartError, match="HOST:PORT"):
        check_reachable("nonsense")


def test_auto_with_a_stale_record_fails_and_removes_it(tmp_path, monkeypatch):
    import lab.agent.ray_runtime as rt

    stale = tmp_path / "ray_current_cluster"
    stale.write_text("127.0.0.1:1")
    monkeypatch.setattr(rt, "_current_cluster_file", lambda: stale)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    with pytest.raises(RayStartError, match="is gone"):
        connect("auto", 2)
    assert not stale.exists()
    with pytest.raises(RayStartError, match="no running Ray cluster"):
        connect("auto", 2)
