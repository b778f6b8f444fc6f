"""`lab train --agent ans`: one tiny episode writes metrics and checkpoints; --resume goes on.
A `TrainControl` pauses, resumes and stops the trainer, which feeds on_metrics and on_params."""

import json
import threading
import time

import numpy as np
import pytest

from lab.agent import TrainControl
from lab.baselines.ans import load_ans
from lab.baselines.ans.trainer import train
from lab.cli import main
from tests.baselines.ans.helpers import tiny

TINY = ["--set", "model.size=8", "--set", "model.window=16", "--set", "model.channels=(4,4,4)",
        "--set", "model.hidden=8", "--set", "train.num_envs=1", "--set", "train.rollout=2",
        "--set", "train.max_steps=50", "--set", "ppo.epochs=1", "--set", "ppo.minibatches=1"]


def _records(out):
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_train_then_resume(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--agent", "ans", "--goals", "4", "--out", str(out), *TINY]
    assert main([*args, "--episodes", "1"]) == 0
    recs = _records(out)
    updates = [r for r in recs if r["kind"] == "update"]
    episodes = [r for r in recs if r["kind"] == "episode"]
    assert updates and episodes and 0 < episodes[0]["coverage_ratio"] <= 1
    assert {"policy_loss", "value_loss", "entropy"} <= set(updates[0])
    cfg, _, _, counters = load_ans(out / "ans.ckpt")
    assert cfg.goals == 4 and counters["episodes"] >= 1
    first = counters["updates"]
    assert (out / "last.npz").is_file() and (out / "summary.json").is_file()
    assert json.loads((out / "summary.json").read_text())["stopped"] is False

    assert main([*args, "--episodes", "2", "--resume"]) == 0
    _, _, _, counters = load_ans(out / "last.npz")
    assert counters["updates"] > first and counters["episodes"] >= 2
    recs2 = _records(out)
    assert recs2[: len(recs)] == recs  # appended, not rewritten
    new = recs2[len(recs):]
    first_episodes = max(r["episode"] for r in episodes)
    assert [r["updates"] for r in new if r["kind"] == "update"][0] == first + 1
    assert [r["episode"] for r in new if r["kind"] == "episode"][0] == first_episodes + 1
    assert [r["updates"] for r in recs2 if r["kind"] == "update"][-1] == counters["updates"]


@pytest.mark.parametrize("extra, msg", [
    (["--config", "paper"], "--config is an NTS option"),
    (["--set", "train.discount=0.9"], "discount is a ppo setting"),
    (["--set", "train.seed=3"], "use its own option"),
    (["--resume"], "no checkpoint"),
    (["--pose-estimator", "scan"], "add --noise"),
    (["--noise", "--pose-estimator", "true"], "unknown pose estimator 'true'"),
    (["--set", "train.noise=true"], "use its own option"),
])
def test_refusals(tmp_path, capsys, extra, msg):
    assert main(["train", "--agent", "ans", "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def _wait(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        time.sleep(0.02)


@pytest.mark.slow
def test_control_pauses_resumes_and_stops_and_the_hooks_hear_everything(tmp_path):
    out, control = tmp_path / "run", TrainControl()
    records, params = [], []
    result = {}
    thread = threading.Thread(target=lambda: result.update(train(
        tiny(episodes=10_000), out, control=control, on_metrics=records.append,
        on_params=params.append)), daemon=True)
    thread.start()
    try:
        _wait(lambda: len(params) >= 2 or not thread.is_alive(), 120, "two updates")
        control.pause()
        _wait(lambda: control.status()["state"] == "paused" or not thread.is_alive(), 30,
              "the trainer to reach its pause point")
        n_params, n_records = len(params), len(records)
        time.sleep(0.3)  # a paused trainer sends nothing
        assert (len(params), len(records)) == (n_params, n_records)
        control.resume()
        _wait(lambda: len(params) > n_params or not thread.is_alive(), 60, "the next update")
        control.pause()
        _wait(lambda: control.status()["state"] == "paused" or not thread.is_alive(), 30,
              "the second pause")
    finally:
        control.stop()  # wakes a paused trainer
        thread.join(60)
    assert not thread.is_alive()
    summary = json.loads((out / "summary.json").read_text())
    assert result["stopped"] is True and summary["stopped"] is True
    assert control.status()["state"] == "stopped"
    on_file = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert records == on_file  # every record reached on_metrics
    updates = [r for r in records if r["kind"] == "update"]
    assert len(params) == len(updates) == summary["updates"]  # new params after each update
    _, saved, _, counters = load_ans(out / "ans.ckpt")  # the stop kept what was learnt
    assert counters["updates"] == summary["updates"]
    for a, b in zip(jax_leaves(saved), jax_leaves(params[-1])):
        np.testing.assert_array_equal(a, b)
    assert control.status()["updates"] == summary["updates"]


def jax_leaves(tree):
    import jax

    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


def test_under_noise_the_envs_refine_the_odometry_with_the_chosen_estimator(tmp_path, capsys):
    from lab.baselines.ans.config import ConfigError
    from lab.baselines.ans.trainer import make_envs

    for kind, want in (("scan", True), ("none", False)):
        envs = make_envs(tiny(noise=True, pose_estimator=kind))
        env = envs.envs[0].unwrapped
        assert env.noise_model is not None and env.pose_estimator is want
        envs.close()
    def learned():  # the caller's learned estimator factory goes to the env as given
        raise AssertionError("only built when an episode starts")

    envs = make_envs(tiny(noise=True), learned)
    assert envs.envs[0].unwrapped.pose_estimator is learned
    envs.close()
    clean = make_envs(tiny(), learned).envs[0].unwrapped  # no noise: nothing to refine
    assert clean.noise_model is None and clean.pose_estimator is False
    with pytest.raises(ConfigError, match="learned pose estimator"):
        train(tiny(noise=True), tmp_path / "none")
    assert not (tmp_path / "none").exists()  # refused before anything is written
    # lab train builds the learned one (NTS's pose net) and records the choice
    out = tmp_path / "run"
    assert main(["train", "--agent", "ans", "--goals", "4", "--out", str(out), *TINY,
                 "--episodes", "1", "--noise"]) == 0
    cfg, _, _, _ = load_ans(out / "ans.ckpt")
    assert cfg.noise is True and cfg.pose_estimator == "learned"
