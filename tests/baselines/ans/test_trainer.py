"""`lab train --agent ans`: one tiny episode writes metrics and checkpoints; --resume goes on."""

import json

import pytest

from lab.baselines.ans import load_ans
from lab.cli import main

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
    (["--actors", "2"], "--actors is an NTS option"),
    (["--set", "train.discount=0.9"], "discount is a ppo setting"),
    (["--set", "train.seed=3"], "use its own option"),
    (["--resume"], "no checkpoint"),
])
def test_refusals(tmp_path, capsys, extra, msg):
    assert main(["train", "--agent", "ans", "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1
