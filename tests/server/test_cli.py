"""`lab serve`: prints its URL, serves the page, warns when not bound to loopback, fails cleanly."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

import pytest

pytestmark = pytest.mark.slow


def _serve(tmp_path, *args):
    env = dict(os.environ, LAB_HOME=str(tmp_path / "home"), PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "lab.cli", "serve", "--port", "0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _wait_url(proc, timeout=120.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                raise AssertionError(f"lab serve exited: {proc.stderr.read()}")
            continue
        m = re.search(r"NTS Lab is running at (http://\S+)", line)
        if m:
            return m.group(1)
    raise AssertionError("no URL printed")


def _stop(proc) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=90)  # a busy machine: exit waits for a compile
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def test_serve_prints_its_url_and_serves_the_page(tmp_path):
    proc = _serve(tmp_path)
    try:
        url = _wait_url(proc)
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
    finally:
        err = _stop(proc)
    assert "warning" not in err
    assert proc.returncode == 0


def test_serve_warns_once_when_bound_beyond_loopback(tmp_path):
    proc = _serve(tmp_path, "--host", "0.0.0.0")
    try:
        url = _wait_url(proc)
        assert url.startswith("http://")
    finally:
        err = _stop(proc)
    assert err.count("warning: binding 0.0.0.0") == 1


def test_serve_unknown_scene_is_one_line_error(tmp_path):
    proc = _serve(tmp_path, "--scene", "no-such-scene")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert (
        len(lines) == 1 and lines[0].startswith("lab serve: error:") and "no-such-scene" in lines[0]
    )
    assert "Traceback" not in err
