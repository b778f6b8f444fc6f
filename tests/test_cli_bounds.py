"""Every knob of the command line is checked before any work starts: nonsense, sizes no
machine could run and unwritable outputs are one line and exit status 2, nothing written."""

from __future__ import annotations

import pytest

from lab.cli import main

CASES = [
    (["train", "--set", "search.num_simulations=abc"], "num_simulations must be an integer"),
    (["train", "--set", "search.num_simulations=9**9**9"], "num_simulations must be an integer"),
    (["train", "--set", "search.num_simulations=1.5"], "num_simulations must be an integer"),
    (["train", "--set", "search.num_simulations=1000000000"], "num_simulations = 1000000000"),
    (["train", "--set", "train.learning_rate=nan"], "learning_rate must be a finite number"),
    (["train", "--set", "train.learning_rate=-1"], "learning_rate = -1 is outside"),
    (["train", "--set", "train.learning_rate=1e999"], "learning_rate must be a finite number"),
    (["train", "--set", "model.hidden_channels=1000000"], "hidden_channels = 1000000"),
    (["train", "--set", "model.frame_size=100000"], "frame_size = 100000"),
    (["train", "--set", "model.map_size=4096"], "map_size = 4096"),
    (["train", "--set", "model.value_support=10000000"], "value_support = 10000000"),
    (["train", "--set", "train.trajectories=100000000"], "trajectories = 100000000"),
    (["train", "--set", "train.reward_scale=0"], "reward_scale = 0 is outside"),
    (["train", "--set", "loss.l2=nan"], "l2 must be a finite number"),
    (["train", "--set", "loss.unroll_steps=1000000"], "unroll_steps = 1000000"),
    (["train", "--max-minutes", "nan"], "max_minutes must be a finite number"),
    (["train", "--max-minutes", "-5"], "max_minutes = -5.0 is outside"),
    (["train", "--out", "/dev/null"], "--out /dev/null is not a folder"),
    (["train", "--out", "/proc/lab-run"], "--out /proc/lab-run: cannot write"),
    (["race", "--agents", "frontier", "random", "--episodes", "1000000000"],
     "--episodes must be in [1, 1000]"),
    (["race", "--agents", "frontier", "random", "--max-steps", "1000000000000"],
     "--max-steps must be in [1, 20000]"),
    (["race", "--agents", "frontier", "random", "--json", "/proc/version"],
     "--json /proc/version: cannot write"),
    (["race", "--agents", "frontier", "random", "--json", "/tmp"], "--json /tmp is a folder"),
    (["race", "--agents", "frontier", "x" * 10000], "longer than 128 characters"),
    (["eval", "--agent", "random", "--episodes", "1000000000"], "--episodes must be in"),
    (["eval", "--agent", "random", "--json", "/tmp"], "--json /tmp is a folder"),
    (["eval", "--agent", "random", "--goals", "100000"], "--goals must be in [1, 32]"),
    (["serve", "--goals", "100000"], "--goals must be in [1, 32]"),
    (["serve", "--max-upload-mb", "inf"], "--max-upload-mb must be in (0, 200]"),
    (["serve", "--max-upload-mb", "1e300"], "--max-upload-mb must be in (0, 200]"),
    (["serve", "--max-upload-mb", "nan"], "--max-upload-mb must be in (0, 200]"),
    (["serve", "--max-upload-mb", "-1"], "--max-upload-mb must be in (0, 200]"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_a_bad_knob_is_one_line_before_any_work(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "home"))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "home" / "runs").exists()  # nothing started
