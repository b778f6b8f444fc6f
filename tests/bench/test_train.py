"""`lab bench train --json` writes every key (a tiny run: the figures are not checked)."""

import json

import pytest

from lab.bench.train import PACE_KEYS
from lab.cli import main


@pytest.mark.slow
def test_bench_train_writes_every_key(tmp_path, capsys):
    out = tmp_path / "train.json"
    # the learner of the NTS training tests (batch 4, K = 2): one compiled update for both
    args = ["bench", "train", "--json", str(out), "--seconds", "2", "--max-steps", "30",
            "--num-envs", "2", "--set", "train.trajectories=1", "--set",
            "train.samples_per_trajectory=4", "--set", "loss.unroll_steps=2", "--set",
            "loss.td_steps=2", "--set", "train.warmup_decisions=0"]
    assert main(args) == 0
    result = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == result
    for key in (*PACE_KEYS, "backend", "learning", "num_envs", "batch_size", "seconds"):
        assert key in result, key
    assert result["learning"] is True and result["batch_size"] == 4 and result["num_envs"] == 2
    assert result["updates_per_min"] >= 0 and result["decisions_per_min"] >= 0  # load-dependent
    assert result["samples_per_min"] == pytest.approx(4 * result["updates_per_min"], rel=1e-3)
    shares = [result[k] for k in ("acting_share", "learning_share", "waiting_share")]
    assert all(0.0 <= s <= 1.0 for s in shares) and sum(shares) <= 1.0 + 1e-6
    # small's local self-play overlaps the learner, and says how busy its thread was (how busy
    # depends on the machine's load: a 2 s window may see it idle)
    assert result["overlap_acting"] is True
    assert 0.0 <= result["background_acting_share"] <= 1.0 + 1e-6


def test_bench_train_rejects_bad_settings(capsys):
    assert main(["bench", "train", "--set", "train.no_such_setting=1"]) == 2
    err = capsys.readouterr().err
    assert "no_such_setting" in err and "Traceback" not in err
    assert main(["bench", "train", "--set", "oops"]) == 2
    assert "SECTION.FIELD=VALUE" in capsys.readouterr().err
