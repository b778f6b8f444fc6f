"""TensorBoard events: the sink writes the finite numbers of each record at its step, a folder
it cannot open costs one warning and nothing else, and `fit` writes tb/ beside metrics.jsonl
(a resumed run adds to the same folder)."""

from __future__ import annotations

import json
import logging

import gymnasium as gym
import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit
from lab.agent.tensorboard import TensorBoardLog, scalar_fields


def read_events(folder) -> EventAccumulator:
    """Every event file under `folder`, scalars and images unsampled."""
    acc = EventAccumulator(str(folder), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    return acc


def points(acc: EventAccumulator, tag: str) -> list[tuple[int, float]]:
    return [(e.step, e.value) for e in acc.Scalars(tag)]


def test_scalar_fields_keep_only_finite_numbers():
    record = {"kind": "update", "loss": 0.5, "updates": 3, "flag": True, "name": "studio",
              "missing": None, "bad": float("nan"), "far": float("inf"),
              "np": np.float32(2.0), "n": np.int64(4), "nested": {"a": 1}}
    assert scalar_fields(record, skip=("updates",)) == {"loss": 0.5, "np": 2.0, "n": 4.0}


def test_records_become_scalars_at_their_own_step(tmp_path):
    tb = TensorBoardLog(tmp_path / "tb", steps={"update": "updates"})
    tb({"kind": "update", "updates": 5, "env_steps": 40, "loss": 1.5, "note": "x"})
    tb({"kind": "update", "updates": 10, "env_steps": 80, "loss": 0.75})
    tb({"env_steps": 80, "train_return": 12.0, "unused": None})  # no kind: "train" at env_steps
    tb({"kind": "update", "loss": 9.0})  # no step field: skipped
    tb.close()
    acc = read_events(tmp_path / "tb")
    assert points(acc, "update/loss") == [(5, 1.5), (10, 0.75)]
    assert points(acc, "update/env_steps") == [(5, 40.0), (10, 80.0)]
    assert points(acc, "train/train_return") == [(80, 12.0)]
    tags = set(acc.Tags()["scalars"])
    assert "update/updates" not in tags and "update/note" not in tags
    assert not tb.active
    tb({"kind": "update", "updates": 20, "loss": 0.1})  # after close: nothing, no error


def test_an_unusable_folder_costs_one_warning_and_nothing_else(tmp_path, caplog):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    tb = TensorBoardLog(blocked / "tb")
    with caplog.at_level(logging.WARNING, logger="lab.agent.tensorboard"):
        for i in range(3):
            tb({"env_steps": i, "loss": 1.0})
        tb.image("map", np.zeros((4, 4, 3), np.uint8), 1)
        tb.close()
    warnings = [r for r in caplog.records if r.name == "lab.agent.tensorboard"]
    assert len(warnings) == 1 and "training goes on" in warnings[0].getMessage()
    assert not tb.active


def test_image_is_written_and_checked(tmp_path):
    tb = TensorBoardLog(tmp_path / "tb")
    picture = np.zeros((6, 10, 3), np.uint8)
    picture[:, :5, 0] = 255
    tb.image("maps/x", picture, 7)
    with pytest.raises(ValueError, match=r"\[H, W, 3\] uint8"):
        tb.image("maps/x", np.zeros((6, 10)), 8)
    tb.close()
    (event,) = read_events(tmp_path / "tb").Images("maps/x")
    assert (event.step, event.width, event.height) == (7, 10, 6)


def test_the_replay_gives_its_newest_episode_for_pictures_of_it():
    from lab.agent import ReplayBuffer

    from .agent_helpers import random_episode

    rng = np.random.default_rng(0)
    buf = ReplayBuffer(3, 2, 2, 0.9, capacity=20, seed=0)
    assert buf.latest() is None
    eps = [random_episode(rng, 8, 3) for _ in range(4)]  # 32 steps: the oldest are dropped
    for ep in eps:
        buf.add(ep)
        assert buf.latest() is ep
    assert buf.num_episodes < 4


def _cartpole():
    return gym.make("CartPole-v1")


def _model() -> MuZeroModel:
    return MuZeroModel(
        ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,), value_support=5,
                    reward_support=2),
        SearchConfig(num_simulations=4),
    )


def _small(**kw) -> TrainConfig:
    base = dict(unroll_steps=2, td_steps=3, batch_size=8, num_envs=2, replay_ratio=0.5,
                warmup_env_steps=10, eval_every=40, eval_episodes=2, log_every=20,
                max_env_steps=40)
    base.update(kw)
    return TrainConfig(**base)


def _records(out) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.slow
def test_fit_writes_tensorboard_scalars_at_the_env_steps_of_its_records(tmp_path):
    out = tmp_path / "run"
    fit(_model(), _cartpole, _small(), out_dir=out, progress=False)
    records = _records(out)
    train = [r for r in records if "train_return" in r]
    evals = [r for r in records if "eval_mean" in r]
    assert train and evals
    acc = read_events(out / "tb")
    assert points(acc, "train/train_return") == [(r["env_steps"], r["train_return"])
                                                 for r in train]
    assert points(acc, "eval/eval_mean") == [(r["env_steps"], r["eval_mean"]) for r in evals]
    learnt = [r for r in train if r["updates"]]
    assert learnt
    for key in ("loss", "value_loss", "reward_loss", "policy_loss", "samples_per_min"):
        assert [s for s, _ in points(acc, f"train/{key}")][-1] == learnt[-1]["env_steps"], key
        assert points(acc, f"train/{key}")[-1][1] == pytest.approx(learnt[-1][key]), key
    # the achieved replay ratio, updates per env step of this run
    assert learnt[-1]["replay_ratio"] == learnt[-1]["updates"] / learnt[-1]["env_steps"]
    # the search trees' depth: 4 simulations over 2 actions reach at least depth 2 (a root
    # child is visited twice), at most 4
    depths = [v for _, v in points(acc, "train/tree_depth")]
    assert depths and all(2 <= d <= 4 for d in depths), depths
    # a resumed run adds its events beside the first run's: one run for TensorBoard
    fit(_model(), _cartpole, _small(max_env_steps=60), out_dir=out, progress=False,
        resume=out / "last.npz")
    assert len(list((out / "tb").glob("events.out.tfevents.*"))) == 2
    train = [r for r in _records(out) if "train_return" in r]
    steps = [s for s, _ in points(read_events(out / "tb"), "train/train_return")]
    assert steps == [r["env_steps"] for r in train] and steps[-1] >= 60


def test_fit_without_an_out_dir_writes_no_events(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fit(_model(), _cartpole, _small(max_env_steps=10, eval_every=10**9), progress=False)
    assert not any(tmp_path.rglob("events.out.tfevents.*"))
