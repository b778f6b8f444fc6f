"""Before its first update a training run says it is compiling; JAX's persistent cache of
compiled programs lives under LAB_HOME unless the user chose another folder."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import lab.nts
from lab.session.training import Training, phase
from lab.session.xla import CACHE_ENV, compilation_cache_dir, enable_compilation_cache
from tests.browser.helpers import wait_for


def test_phase_is_compiling_only_while_running_before_the_first_update():
    assert phase("running", updated=False) == "compiling"
    assert phase("running", updated=True) == "running"
    assert phase("paused", updated=False) == "paused"
    assert phase("finished", updated=False) == "finished"


def test_a_run_reports_compiling_until_its_first_update(monkeypatch, tmp_path):
    compiled, updated = threading.Event(), threading.Event()

    def fake_train(config, out_dir, *, control, on_metrics, **kwargs):
        compiled.wait(30)  # XLA at work: no record yet
        control.report(updates=1)
        on_metrics({"kind": "update", "updates": 1, "loss": 2.0})
        updated.wait(30)
        return {}

    monkeypatch.setattr(lab.nts, "train", fake_train)
    training = Training(lambda params, cfg: None, lambda: None, lambda: tmp_path, goals=10)
    try:
        st = training.start("small")
        assert st["phase"] == "compiling" and st["first_update_s"] is None
        assert st["demonstrations"]  # the small recipe starts with frontier demonstrations
        compiled.set()
        wait_for(lambda: training.status()["phase"] == "running", 30, "the first update")
        st = training.status()
        assert st["updates"] == 1 and st["first_update_s"] >= 0.0
    finally:
        compiled.set()
        updated.set()
    wait_for(lambda: not training.active, 30, "the run's end")
    assert training.status()["phase"] == "finished"


def test_the_cache_folder_is_the_users_or_under_lab_home(monkeypatch, tmp_path):
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "home"))
    monkeypatch.delenv(CACHE_ENV, raising=False)
    assert compilation_cache_dir() == tmp_path / "home" / "xla-cache"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "mine"))
    assert compilation_cache_dir() == tmp_path / "mine"
    assert enable_compilation_cache() == tmp_path / "mine"  # the user's choice is kept


def test_a_fresh_process_writes_its_compiled_programs_under_lab_home(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != CACHE_ENV}
    env.update(LAB_HOME=str(tmp_path / "home"), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
               JAX_PLATFORMS="cpu")
    code = (
        "import jax, jax.numpy as jnp\n"
        "from lab.session.xla import enable_compilation_cache\n"
        "print(enable_compilation_cache())\n"
        "jax.jit(lambda x: jnp.sin(x) * 3 + 1)(jnp.arange(7.0)).block_until_ready()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    folder = tmp_path / "home" / "xla-cache"
    assert out.strip() == str(folder)
    assert any(folder.iterdir()), "no compiled program was cached"
