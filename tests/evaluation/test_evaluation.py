"""`evaluate`, the agent registry and the `lab eval` CLI (JSON shape, plot, errors)."""

from __future__ import annotations

import json

import pytest

from lab.cli import main
from lab.evaluation import evaluate, expand_scenes, make_agent
from lab.scenes import SMALL_SCENE


def test_evaluate_json_shape():
    res = evaluate(
        make_agent("random", goals=4),
        [SMALL_SCENE],
        episodes=2,
        seed=5,
        max_steps=60,
        env_kwargs={"frame_size": 32, "map_size": 32},
    )
    assert res["agent"] == "random" and len(res["episodes"]) == 2
    for k, e in enumerate(res["episodes"]):
        assert {"scene", "seed", "coverage_m2", "coverage_ratio", "curve"} <= set(e)
        assert e["seed"] == 5 + k and e["scene"] == SMALL_SCENE and len(e["curve"]) == 2
        assert 0 <= e["coverage_ratio"] <= 1
    ratios = [e["coverage_ratio"] for e in res["episodes"]]
    assert res["mean_coverage_ratio"] == pytest.approx(sum(ratios) / 2, abs=1e-5)
    assert {"mean_coverage_m2", "std_coverage_ratio", "std_coverage_m2"} <= set(res)
    json.dumps(res)


def test_expand_scenes():
    assert expand_scenes("val", 3) == ["val-0", "val-1", "val-2"]
    assert expand_scenes(["studio", "val"], 2) == ["studio", "studio", "val-0", "val-1"]
    with pytest.raises(ValueError):
        expand_scenes([], 1)


def test_unknown_agent():
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("oracle")


def test_cli_writes_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "eval.json", tmp_path / "curves.png"
    rc = main(
        [
            "eval",
            "--agent",
            "frontier",
            "--scenes",
            SMALL_SCENE,
            "--episodes",
            "1",
            "--max-steps",
            "50",
            "--json",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["agent"] == "frontier" and len(data["episodes"]) == 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "mean coverage" in capsys.readouterr().out


def test_cli_bad_scene_is_one_line(tmp_path, capsys):
    rc = main(
        [
            "eval",
            "--agent",
            "random",
            "--scenes",
            str(tmp_path / "nope.png"),
            "--episodes",
            "1",
            "--json",
            str(tmp_path / "x.json"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("lab eval: error:") and "Traceback" not in err
    assert not (tmp_path / "x.json").exists()
