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
    result = data["agents"]["frontier"]
    assert result["agent"] == "frontier" and len(result["episodes"]) == 1
    assert data["command"].startswith("lab eval --agent frontier")
    assert [r["agent"] for r in data["rows"]] == ["frontier"] and data["comparisons"] == []
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| frontier | 1 |" in capsys.readouterr().out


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
    kw = {"episodes": 2, "seed": 1, "max_steps": 100,
          "env_kwargs": {"frame_size": 32, "map_size": 32}}
    res = evaluate(make_agent("random", goals=4), [SMALL_SCENE], **kw)
    for e in res["episodes"]:
        ratios = np.asarray(e["curve"]) / e["explorable_m2"]
        assert e["auc_ratio"] == pytest.approx(ratios.mean(), abs=1e-4)
        assert e["auc_ratio"] <= e["coverage_ratio"] + 1e-6
        assert "obstacle_iou" not in e and "sensor_pose_error_m" not in e
    assert res["mean_auc_ratio"] == pytest.approx(
        np.mean([e["auc_ratio"] for e in res["episodes"]]), abs=1e-5
    )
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
    assert res["mean_end_sensor_pose_error_m"] < res["mean_end_odometry_pose_error_m"]
    kw["env_kwargs"]["pose_estimator"] = False  # the robot's pose is its odometry
    res = evaluate(make_agent("frontier", goals=4), [SMALL_SCENE], **kw)
    assert res["mean_sensor_pose_error_m"] == res["mean_odometry_pose_error_m"] > 0


def test_eval_cli_refuses_a_pose_estimator_without_noise(capsys):
    from lab.cli import main

    assert main(["eval", "--agent", "random", "--pose-estimator", "scan", "--episodes",
                 "1"]) != 0
    assert "--noise" in capsys.readouterr().err


def test_pose_estimator_option():
    from lab.evaluation.cli import estimator_option
    from lab.sim.framematch import FrameMatcher

    assert estimator_option(None) is False and estimator_option("none") is False
    assert estimator_option("scan") is True
    assert estimator_option("true") == "true"
    assert isinstance(estimator_option("learned")(), FrameMatcher)  # the shipped net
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


def test_several_agents_run_the_same_episodes_and_compare(tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = main(["eval", "--agents", "frontier", "random", "--scenes", SMALL_SCENE, "--episodes",
               "2", "--max-steps", "60", "--compare", "frontier", "random", "--json", str(out)])
    assert rc == 0
    data = json.loads(out.read_text())
    f, r = (data["agents"][n]["episodes"] for n in ("frontier", "random"))
    assert [(e["scene"], e["seed"]) for e in f] == [(e["scene"], e["seed"]) for e in r]
    (c,) = data["comparisons"]
    diff = np.array([a["coverage_ratio"] - b["coverage_ratio"] for a, b in zip(f, r)])
    assert c["coverage_ratio"]["diff"] == pytest.approx(diff.mean(), abs=1e-5)
    assert c["coverage_ratio"]["se"] == pytest.approx(diff.std(ddof=1) / np.sqrt(2), abs=1e-5)
    printed = capsys.readouterr().out
    assert "frontier - random over 2 episodes" in printed and "| random | 2 |" in printed
    for bad, why in ((["--compare", "frontier", "nts4"], "nts4 is not among"),
                     (["--set", "loss.discount=0.9"], "sets only search"),
                     (["--set", "num_simulations=3"], "SECTION.FIELD=VALUE")):
        assert main(["eval", "--agents", "frontier", "random", "--episodes", "1", *bad]) == 2
        assert why in capsys.readouterr().err
    assert main(["eval", "--agent", "frontier:stale_window=0", "--episodes", "1"]) == 2
    assert "does not search" in capsys.readouterr().err


def test_paired_comparison_by_hand():
    from lab.evaluation.compare import paired, row

    def result(values):
        return {"episodes": [{"scene": f"s{i}", "seed": i, "coverage_ratio": v,
                              "coverage_ratio_500": v / 2, "auc_ratio": v / 3}
                             for i, v in enumerate(values)]}

    a, b = result([0.9, 0.8, 0.7, 0.6]), result([0.5, 0.5, 0.5, 0.5])
    c = paired("a", a, "b", b)
    d = np.array([0.4, 0.3, 0.2, 0.1])
    assert c["coverage_ratio"]["diff"] == pytest.approx(0.25)
    assert c["coverage_ratio"]["se"] == pytest.approx(d.std(ddof=1) / 2, abs=1e-5)
    assert c["coverage_ratio"]["verdict"] == "ahead" and c["headroom"] == pytest.approx(0.5)
    assert paired("b", b, "a", a)["coverage_ratio"]["verdict"] == "behind"
    # a lead inside two standard errors is level
    noisy = result([0.9, 0.1, 0.9, 0.3])
    assert paired("n", noisy, "b", b)["coverage_ratio"]["verdict"] == "level"
    assert row("a", a)["coverage_ratio"]["mean"] == pytest.approx(0.75)
    with pytest.raises(ValueError, match="same episodes"):
        paired("a", a, "b", result([0.5, 0.5, 0.5]))


def test_coverage_at_a_step_reads_the_curve():
    from lab.evaluation.evaluate import coverage_at

    curve = [1.0 * (k + 1) for k in range(40)]  # a point every 25 steps
    assert coverage_at(curve, 500, 40.0, 1.0) == pytest.approx(20.0 / 40.0)
    assert coverage_at(curve[:10], 500, 40.0, 0.3) == 0.3  # ended before step 500
    with pytest.raises(ValueError, match="multiple"):
        coverage_at(curve, 510, 40.0, 1.0)


def test_registry_names_the_shipped_agents():
    from lab.evaluation.registry import is_nts

    assert is_nts("nts10") and is_nts("nts4") and is_nts("runs/x/agent.ckpt")
    assert not is_nts("frontier") and not is_nts("ntsx")
    assert make_agent("nts4").goals == 4 and make_agent("nts10").goals == 10
    assert make_agent("nts10", search={"stale_window": 0}).stale_window == 0
    assert make_agent("nts10").utility_prior == 1.0
    assert make_agent("nts10", search={"utility_prior": 0}).utility_prior == 0.0
    with pytest.raises(ValueError, match="unknown search setting"):
        make_agent("nts10", search={"discount": 0.9})
