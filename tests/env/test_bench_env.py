"""`lab bench env` runs and reports its keys (the figures themselves are not asserted)."""

from __future__ import annotations

import json

from lab.cli import main


def test_bench_env_smoke(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(
        [
            "bench",
            "env",
            "--json",
            str(out),
            "--scene",
            "studio",
            "--episodes",
            "1",
            "--steps",
            "30",
            "--sizes",
            "32",
            "--all-cores",
            "--mesh-scene",
            "",
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    for key in (
        "steps_per_s_32",
        "render_ms_32",
        "peak_memory_mb",
        "mapping_ms_per_step_32",
        "planning_ms_per_step_32",
    ):
        assert data[key] > 0, key
