"""Recordings are data from outside: every hostile case and mutated recording is refused
with one SessionError line, or opens and plays every frame, within the time and memory bounds
of any other input (`tests.fuzz.bounded`); `lab replay list` shows a bad file as one row."""

from __future__ import annotations

import json
import os

import pytest

from tests.fuzz import bounded, recordings

CASES = int(os.environ.get("LAB_FUZZ_CASES", "200")) // 2
START = int(os.environ.get("LAB_FUZZ_START", "0"))


@pytest.mark.slow
def test_named_hostile_recordings_are_refused_in_bounds():
    names = list(recordings.REGRESSION)
    results = bounded.run_cases(names, timeout=900)
    assert bounded.problems(results) == []
    for r in results:
        expect = recordings.REGRESSION[r["name"]][0]
        assert r["outcome"] == expect, (r["name"], r["outcome"], r["message"])
        if r["outcome"] == "refused":
            assert r["error"] == "SessionError" and "\n" not in r["message"], r


@pytest.mark.slow
def test_mutated_recordings_are_refused_typed_or_play_in_bounds():
    results = bounded.run_cases(recordings.fuzz_names(CASES, START), timeout=900 + 5 * CASES)
    assert bounded.problems(results) == []
    outcomes = {r["outcome"] for r in results}
    assert outcomes == {"refused", "accepted"}, outcomes  # the mutations bite, and some pass


def test_replay_list_shows_a_bad_file_as_one_row(tmp_path, monkeypatch, capsys):
    from lab.cli import main

    monkeypatch.setenv("LAB_HOME", str(tmp_path))
    folder = tmp_path / "recordings"
    folder.mkdir()
    good = recordings.seed_arrays()
    (folder / "good.npz").write_bytes(recordings.npz_bytes(good))
    bad = dict(good)
    meta = json.loads(bad["meta"].tobytes())
    meta["frames"] = float("nan")
    (folder / "bad.npz").write_bytes(recordings.npz_bytes(recordings._with_meta(bad, meta)))
    (folder / "junk.npz").write_bytes(b"not a zip")
    assert main(["replay", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    by_name = {line.split()[0]: line for line in lines}
    assert "unreadable:" not in by_name["good.npz"] and "decisions" in by_name["good.npz"]
    assert "unreadable:" in by_name["bad.npz"] and "frames" in by_name["bad.npz"]
    assert "unreadable:" in by_name["junk.npz"]
    assert main(["replay", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert sorted(r["ok"] for r in rows) == [False, False, True]
