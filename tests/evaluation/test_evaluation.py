"""`evaluate`, the agent registry and the `lab eval` CLI (JSON shape, plot, errors)."""

from __future__ import annotations

import json

import numpy as np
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


def test_auc_ratio_by_hand():
    from lab.evaluation.evaluate import auc_ratio

    assert auc_ratio([1.0, 2.0, 3.0], 4.0, 0.9) == pytest.approx(0.5)
    assert auc_ratio([], 4.0, 0.25) == 0.25  # too short to sample the curve
    with pytest.raises(ValueError, match="explorable"):
        auc_ratio([1.0], 0.0, 0.0)


class _SlamOracle:
    """A frontier agent that reports fixed SLAM metrics and hands the env the TRUE pose as
    its corrected pose (a perfect pose estimator)."""

    name = "oracle"
    goals = 4

    def __init__(self, correct: bool):
        from lab.baselines import FrontierAgent

        self.inner, self.correct = FrontierAgent(goals=4), correct

    def reset(self, obs, info, seed=None):
        self.inner.reset(obs, info, seed)

    def act(self, obs, info):
        d = self.inner.act(obs, info)
        d.extras.update(obstacle_iou=0.5, explored_iou=0.75, pose_error_m=0.0)
        if self.correct:
            d.extras["corrected_pose"] = np.asarray(info["pose"])
        return d


def test_every_agent_gets_auc_and_slam_agents_their_metrics():
    kw = {"episodes": 2, "seed": 1, "max_steps": 100, "env_kwargs": {"frame_size": 32, "map_size": 32}}
    res = evaluate(make_agent("random", goals=4), [SMALL_SCENE], **kw)
    for e in res["episodes"]:
        ratios = np.asarray(e["curve"]) / e["explorable_m2"]
        assert e["auc_ratio"] == pytest.approx(ratios.mean(), abs=1e-4)
        assert e["auc_ratio"] <= e["coverage_ratio"] + 1e-6
        assert "obstacle_iou" not in e and "sensor_pose_error_m" not in e
    assert res["mean_auc_ratio"] == pytest.approx(np.mean([e["auc_ratio"] for e in res["episodes"]]),
                                                  abs=1e-5)
    res = evaluate(_SlamOracle(correct=False), [SMALL_SCENE], **kw)
    assert res["mean_obstacle_iou"] == 0.5 and res["mean_explored_iou"] == 0.75
    assert res["mean_pose_error_m"] == 0.0 and "mean_sensor_pose_error_m" not in res


def test_a_corrected_pose_reaches_the_env_under_noise():
    kw = {"episodes": 1, "seed": 0, "max_steps": 300,
              "env_kwargs": {"frame_size": 32, "map_size": 32, "noise": True}}
    drift = evaluate(_SlamOracle(correct=False), [SMALL_SCENE], **kw)["mean_sensor_pose_error_m"]
    fixed = evaluate(_SlamOracle(correct=True), [SMALL_SCENE], **kw)["mean_sensor_pose_error_m"]
    assert fixed < drift  # re-anchored on the truth every decision
    assert fixed < 0.15


def test_the_env_pose_estimator_is_reported_beside_the_odometry():
    kw = {"episodes": 1, "seed": 1, "max_steps": 300,
          "env_kwargs": {"frame_size": 128, "map_size": 32, "noise": True,
                         "pose_estimator": True}}
    res = evaluate(make_agent("frontier", goals=4), [SMALL_SCENE], **kw)
    assert res["mean_sensor_pose_error_m"] < res["mean_odometry_pose_error_m"]
    kw["env_kwargs"]["pose_estimator"] = False
    res = evaluate(make_agent("frontier", goals=4), [SMALL_SCENE], **kw)
    assert "mean_odometry_pose_error_m" not in res


def test_eval_cli_refuses_a_pose_estimator_without_noise(capsys):
    from lab.cli import main

    assert main(["eval", "--agent", "random", "--pose-estimator", "--episodes", "1"]) != 0
    assert "--noise" in capsys.readouterr().err


def test_pose_estimator_option():
    from lab.evaluation.cli import estimator_option
    from lab.sim.framematch import FrameMatcher, FrameThenScan

    assert estimator_option(None) is False
    assert estimator_option("scan") is True
    assert estimator_option("true") == "true"
    assert isinstance(estimator_option("learned")(), FrameMatcher)  # the shipped net
    chain = estimator_option("learned+scan")()
    assert isinstance(chain, FrameThenScan) and chain.first.readout is not None
    with pytest.raises(ValueError, match="unknown pose estimator"):
        estimator_option("magic")
    with pytest.raises(ValueError, match="needs --pose-estimator learned"):
        estimator_option("scan", "x.ckpt")


def test_scan_or_no_estimator_does_not_load_the_network():
    import subprocess
    import sys

    code = ("import sys; from lab.evaluation.cli import estimator_option; "
            "estimator_option('scan'); estimator_option(None); print('jax' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
