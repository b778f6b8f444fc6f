"""The Train tab's trainer gets `Training.defaults` (what `lab serve --train-actors N` sets);
a start's own keyword arguments win."""

from __future__ import annotations

import time

import lab.nts
from lab.session.training import Training


def test_defaults_reach_the_trainer_and_start_kwargs_win(monkeypatch, tmp_path):
    seen: dict = {}

    def fake_train(config, out_dir, **kwargs):
        seen.update(kwargs)
        return {}

    monkeypatch.setattr(lab.nts, "train", fake_train)
    training = Training(lambda params, cfg: None, lambda: None, lambda: tmp_path, goals=10)
    training.defaults.update(actors=2, ray_address="127.0.0.1:6379", max_minutes=5.0)
    training.start("small", max_minutes=1.0)
    deadline = time.monotonic() + 30
    while training.active and time.monotonic() < deadline:
        time.sleep(0.02)
    assert seen["actors"] == 2 and seen["ray_address"] == "127.0.0.1:6379"
    assert seen["max_minutes"] == 1.0
