"""Pose estimators under noise: each agent kind's own, `none` (the raw odometry), the JSON and
the table that record which one every agent used, and the CLI's refusals."""

from __future__ import annotations

import json

import pytest

from lab.cli import main
from lab.evaluation import evaluate, make_agent
from lab.evaluation.cli import pose_estimators
from lab.evaluation.registry import default_pose_estimator
from lab.scenes import SMALL_SCENE

QUICK = ["--scenes", SMALL_SCENE, "--episodes", "1", "--max-steps", "30"]


def test_each_agent_kind_has_its_own_pose_estimator():
    for name in ("nts", "nts10", "nts4", "runs/x/agent.ckpt", "ans"):
        assert default_pose_estimator(name) == "learned", name  # the learned agents' SLAM
    for name in ("random", "frontier", "utility"):
        assert default_pose_estimator(name) == "scan", name
    with pytest.raises(ValueError, match="unknown agent"):
        default_pose_estimator("oracle")
    names = ["nts10:stale_window=0", "utility"]
    assert pose_estimators(names, None, noise=True) == {"nts10:stale_window=0": "learned",
                                                       "utility": "scan"}
    assert pose_estimators(names, "none", noise=True) == dict.fromkeys(names, "none")
    assert pose_estimators(names, "true", noise=True) == dict.fromkeys(names, "true")
    assert pose_estimators(names, None, noise=False) == dict.fromkeys(names)  # nothing drifts


def test_training_under_noise_uses_the_estimator_nts_is_evaluated_with():
    from lab.nts.config import NOISE_POSE_ESTIMATOR

    assert NOISE_POSE_ESTIMATOR == default_pose_estimator("nts10")


class _TruthCorrector:
    """A frontier agent that hands the env the true pose as its corrected pose."""

    name = "truth"
    goals = 4

    def __init__(self):
        from lab.baselines import FrontierAgent

        self.inner = FrontierAgent(goals=4)

    def reset(self, obs, info, seed=None):
        self.inner.reset(obs, info, seed)

    def act(self, obs, info):
        d = self.inner.act(obs, info)
        d.extras["corrected_pose"] = info["pose"]
        return d


def test_no_estimator_leaves_the_robot_on_its_odometry():
    kw = {"episodes": 1, "seed": 2, "max_steps": 150,
          "env_kwargs": {"frame_size": 32, "map_size": 32, "noise": True}}
    for agent, correction in ((make_agent("frontier", goals=4), True),
                              (_TruthCorrector(), False)):  # its correction ignored
        (e,) = evaluate(agent, [SMALL_SCENE], pose_correction=correction, **kw)["episodes"]
        assert e["odometry_pose_error_m"] > 0.0  # the odometry drifts
        assert e["sensor_pose_error_m"] == e["odometry_pose_error_m"]
        assert e["end_sensor_pose_error_m"] == e["end_odometry_pose_error_m"]
    # a correction that reaches the env moves the robot off its odometry (onto the truth here)
    (e,) = evaluate(_TruthCorrector(), [SMALL_SCENE], **kw)["episodes"]
    assert e["sensor_pose_error_m"] < e["odometry_pose_error_m"]


def _eval(tmp_path, capsys, *args):
    out = tmp_path / "eval.json"
    assert main(["eval", *args, *QUICK, "--json", str(out)]) == 0
    return json.loads(out.read_text()), capsys.readouterr().out


def test_the_json_and_the_table_name_each_agents_estimator(tmp_path, capsys):
    data, printed = _eval(tmp_path, capsys, "--agents", "nts4", "random", "--noise")
    assert data["pose_estimator"] is None  # nothing forced: each agent's own
    assert data["pose_estimators"] == {"nts4": "learned", "random": "scan"}
    assert {r["agent"]: r["pose_estimator"] for r in data["rows"]} == data["pose_estimators"]
    for name, kind in data["pose_estimators"].items():
        assert data["agents"][name]["pose_estimator"] == kind
        (e,) = data["agents"][name]["episodes"]
        assert e["sensor_pose_error_m"] < e["odometry_pose_error_m"]  # the estimator helps
    assert "| agent | pose estimator | episodes |" in printed
    assert "| nts4 | learned | 1 |" in printed and "| random | scan | 1 |" in printed

    data, printed = _eval(tmp_path, capsys, "--agents", "frontier", "--noise",
                          "--pose-estimator", "none")
    assert data["pose_estimator"] == "none" and data["rows"][0]["pose_estimator"] == "none"
    (e,) = data["agents"]["frontier"]["episodes"]
    assert e["sensor_pose_error_m"] == e["odometry_pose_error_m"] > 0
    assert "| frontier | none | 1 |" in printed

    data, printed = _eval(tmp_path, capsys, "--agents", "frontier")  # noise-free: none at all
    assert data["rows"][0]["pose_estimator"] is None and data["pose_estimators"] == {
        "frontier": None}
    assert "pose estimator" not in printed and "sensor_pose_error_m" not in json.dumps(data)


@pytest.mark.parametrize("args, why", [
    (["--agent", "nts4", "--pose-estimator", "learned"], "with --noise"),
    (["--agent", "random", "--noise", "--pose-estimator", "magic"],
     "--pose-estimator: unknown pose estimator 'magic'; choose one of none, scan, learned, true"),
    (["--agent", "random", "--pose-net", "x.ckpt"], "only runs with --noise"),
    (["--agents", "random", "utility", "--noise", "--pose-net", "x.ckpt"],
     "no agent uses the learned pose estimator"),
    (["--agent", "random", "--noise", "--pose-estimator", "scan", "--pose-net", "x.ckpt"],
     "no agent uses the learned pose estimator"),
])
def test_bad_pose_estimator_input_is_one_line(tmp_path, capsys, args, why):
    out = tmp_path / "x.json"
    assert main(["eval", *args, "--episodes", "1", "--json", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lab eval: error:") and why in err[0], err
    assert not out.exists() and captured.out == ""
