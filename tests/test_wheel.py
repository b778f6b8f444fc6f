"""The lab as a user who only pip-installs it gets it: the wheel carries the shipped agent and
scenes, and from outside the checkout `lab` lists scenes, evaluates NTS and serves the page.

The wheel is built from a copy of the sources (nothing is written into the checkout) and
installed, without its dependencies, into a fresh virtual environment that finds them in
this one's site-packages through a path file; that file adds the folder to sys.path without
running its .pth files, so the checkout's editable install stays invisible there.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import sysconfig
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

CHECKOUT = Path(__file__).resolve().parents[1]
SHIPPED = ("lab/assets/checkpoints/nts10.ckpt", "lab/assets/checkpoints/nts4.ckpt",
           "lab/assets/checkpoints/ans.ckpt",
           "lab/assets/checkpoints/pose_net.ckpt", "lab/assets/scenes/studio.npz",
           "lab/assets/scenes/cosy-flat.npz")

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("wheel")]


def _run(cmd: list[str], cwd: Path, env: dict, timeout: float = 300) -> str:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout, check=False)
    assert done.returncode == 0, (cmd, done.stdout[-2000:], done.stderr[-3000:])
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path, dict]:
    """(the wheel, the fresh venv's bin folder, an environment for running it)."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    shutil.copytree(CHECKOUT / "lab", src / "lab",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(CHECKOUT / name, src / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
          "-w", str(root / "dist"), str(src)], cwd=root, env=env)
    (wheel,) = (root / "dist").glob("nts_lab-*.whl")
    venv = root / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=root, env=env)
    python = venv / "bin" / "python"
    site = _run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                cwd=root, env=env).strip()
    Path(site, "lab-deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
          str(wheel)], cwd=root, env=env)
    work = root / "elsewhere"
    work.mkdir()
    env = dict(env, LAB_HOME=str(root / "home"), PATH=f"{venv / 'bin'}:{env['PATH']}")
    return wheel, venv / "bin", env


def test_the_wheel_carries_the_shipped_agent_and_scenes(installed):
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [p for p in SHIPPED if p not in names]
    assert missing == [], missing
    stated = re.search(r"a ([0-9.]+) MB wheel", (CHECKOUT / "README.md").read_text())
    assert stated, "the README states the wheel's size"
    assert abs(float(stated.group(1)) - wheel.stat().st_size / 1e6) < 0.15


def test_the_installed_lab_is_the_wheel_not_the_checkout(installed):
    wheel, bin_dir, env = installed
    work = wheel.parents[1] / "elsewhere"
    where = _run([str(bin_dir / "python"), "-c",
                  "import lab, lab.paths; print(lab.__file__); print(lab.paths.CHECKPOINTS_DIR)"],
                 cwd=work, env=env).split()
    assert all(str(CHECKOUT) not in w for w in where) and all("site-packages" in w for w in where)
    version = _run([str(bin_dir / "lab"), "--version"], cwd=work, env=env).strip()
    assert version == f"lab {wheel.name.split('-')[1]}"


def test_scenes_list_and_a_short_nts_eval_from_another_folder(installed):
    wheel, bin_dir, env = installed
    work = wheel.parents[1] / "elsewhere"
    listing = _run([str(bin_dir / "lab"), "scenes", "list"], cwd=work, env=env)
    assert "studio" in listing and "cosy-flat" in listing
    table = _run([str(bin_dir / "lab"), "eval", "--agent", "nts", "--scenes", "studio",
                  "--episodes", "1", "--max-steps", "50"], cwd=work, env=env, timeout=600)
    assert "nts" in table and "studio" in table, table


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_answers_on_loopback(installed):
    wheel, bin_dir, env = installed
    port = _free_port()
    proc = subprocess.Popen([str(bin_dir / "lab"), "serve", "--port", str(port)],
                            cwd=wheel.parents[1] / "elsewhere", env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 300
        page = None
        while page is None and proc.poll() is None and time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
                    page = r.read().decode("utf-8", "replace")
            except OSError:
                time.sleep(0.5)
        assert page is not None, proc.stdout.read() if proc.poll() is not None else "no answer"
        assert "<html" in page.lower()
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
