"""`lab serve` beyond loopback: a random token printed in its URL, required by every request."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import urllib.error
import urllib.parse
import urllib.request

import pytest

from tests.server.test_cli import _serve, _stop, _wait_url


def test_serve_beyond_loopback_prints_a_token_and_requires_it(tmp_path):
    proc = _serve(tmp_path, "--host", "0.0.0.0")
    try:
        url = _wait_url(proc)
        parts = urllib.parse.urlsplit(url)
        token = urllib.parse.parse_qs(parts.query)["token"][0]
        assert re.fullmatch(r"[A-Za-z0-9_-]{32}", token)
        with urllib.request.urlopen(url, timeout=30) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://127.0.0.1:{parts.port}/", timeout=30)
        assert e.value.code == 403
    finally:
        err = _stop(proc)
    assert proc.returncode == 0, err


def test_serve_with_a_bad_token_is_one_line_error(tmp_path):
    env = dict(os.environ, LAB_HOME=str(tmp_path / "home"))
    done = subprocess.run(
        [sys.executable, "-m", "lab.cli", "serve", "--port", "0", "--token", "a b"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith("lab serve: error: --token: a token must be")
