"""`lab.nts.train` with self-play on Ray: two actors train NTS `small` on short episodes,
stop and resume from the checkpoint over the Ray path; `lab train --actors 2` with a bad
address fails in seconds with one line."""

from __future__ import annotations

import json

import pytest

from lab.agent import TrainControl
from lab.agent.ray_runtime import connect
from lab.cli import main
from lab.nts import train

from .test_train import QUICK

ray = pytest.importorskip("ray")
# Half an update per decision: the two actors' round owes one update per call (U = 1), so the
# learner runs the single-update program the local runs compile (U = 2 would compile its own).
RAY_QUICK = {**QUICK, "replay_ratio": 0.5}


@pytest.fixture(scope="module")
def runtime():
    if ray.is_initialized():
        ray.shutdown()
    connect(None, 2)
    yield
    ray.shutdown()


@pytest.mark.slow
def test_two_actors_train_nts_small_then_resume(runtime, tmp_path):
    out = tmp_path / "run"
    control = TrainControl()

    def on_metrics(record):  # stop like a killed learner would: after a checkpointed episode
        # (and after the first update: how many episodes precede it depends on the machine)
        if record["kind"] == "episode" and record["episode"] >= 2 and record["updates"] >= 1:
            control.stop()

    first = train(RAY_QUICK, out, episodes=6, max_steps=40, num_envs=1, actors=2, control=control,
                  on_metrics=on_metrics)
    assert first["stopped"] and first["episodes"] >= 2 and first["updates"] >= 1
    records = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    episodes = [r for r in records if r["kind"] == "episode"]
    assert 0.0 < episodes[-1]["coverage_ratio"] <= 1.0 and "map_loss" in episodes[-1]
    assert {r["scene"] for r in episodes}  # infos came back from the actors
    # the same settings: the resumed run reuses the first run's learner (`shared_learner`)
    more = train(RAY_QUICK, out, episodes=6, max_steps=40, num_envs=1, actors=2, resume=True)
    # two actors can end episodes in the same round: the budget is met, maybe passed by one
    assert first["episodes"] < 6 <= more["episodes"] <= 7
    assert not more["stopped"]
    assert more["updates"] >= first["updates"] and more["decisions"] > first["decisions"]
    assert ray.is_initialized()  # the fixture's runtime: used, left running


@pytest.mark.timeout(60)  # refused before anything is built, not after Ray's connect retries
def test_cli_bad_ray_address_is_one_clear_error(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["train", "--actors", "2", "--ray-address", "127.0.0.1:1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["lab train: error: no Ray cluster reachable at 127.0.0.1:1 (Connection refused)"]
    assert main(["train", "--actors", "2", "--ray-address", "nowhere", "--out", str(out)]) == 2
    assert "HOST:PORT" in capsys.readouterr().err
    assert main(["train", "--actors", "0", "--out", str(out)]) == 2
    assert "--actors" in capsys.readouterr().err
    assert not out.exists()
