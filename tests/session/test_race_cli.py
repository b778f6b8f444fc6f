"""`lab race` and `lab replay list` end to end through `lab.cli.main`."""

from __future__ import annotations

import json

from lab.cli import main


def test_lab_race_json_writes_every_key(tmp_path, capsys):
    out, png = tmp_path / "race.json", tmp_path / "race.png"
    rc = main(["race", "--agents", "frontier", "random", "--scene", "studio", "--seed", "2",
               "--episodes", "2", "--max-steps", "100", "--json", str(out),
               "--plot", str(png)])  # fmt: skip
    assert rc == 0
    result = json.loads(out.read_text())
    assert {"scene", "seed", "episodes", "mode", "max_steps", "agents", "winner", "winners",
            "wins"} <= result.keys()
    assert [a["name"] for a in result["agents"]] == ["frontier", "random"]
    for a in result["agents"]:
        assert {"name", "coverage_ratio", "mid_step", "mid_coverage_ratio", "auc_ratio", "curve",
                "episodes"} <= a.keys()
        assert len(a["curve"]) == 4 and len(a["episodes"]) == 2 and a["mid_step"] == 50
        assert 0 < a["auc_ratio"] <= a["coverage_ratio"] <= 1
        assert 0 < a["mid_coverage_ratio"] <= a["coverage_ratio"]
    assert result["winner"] in ("frontier", "random", "tie")
    assert set(result["winners"]) == {"end", "mid", "auc_ratio"}
    assert png.stat().st_size > 5_000
    out = capsys.readouterr().out
    assert "at step 100" in out and "at step 50" in out and "auc_ratio" in out
    assert f"winner {result['winner']}" in out or "a tie" in out


def test_lab_race_refuses_an_unknown_agent_in_one_line(capsys):
    assert main(["race", "--agents", "frontier", "chess"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown race agent 'chess'" in err


def test_lab_replay_list_json(lab_home, capsys):
    from lab.baselines import FrontierAgent
    from lab.session import Session

    assert main(["replay", "list", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == []
    with Session("studio", agent=FrontierAgent(10), record=True, env_kwargs={"max_steps": 40}) as s:
        while not s.summary()["done"]:
            s.step()
        path = s.last_recording
    (lab_home / "recordings" / "junk.npz").write_bytes(b"junk")
    assert main(["replay", "list", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows[path.name]["ok"] and rows[path.name]["steps"] == 40
    assert rows[path.name]["agent"] == "frontier" and rows[path.name]["scene"] == "studio"
    assert not rows["junk.npz"]["ok"] and "junk.npz" in rows["junk.npz"]["error"]


def test_lab_race_under_noise_gives_each_agent_its_own_pose_estimator(tmp_path, capsys):
    out = tmp_path / "race.json"
    assert main(["race", "--agents", "frontier", "random", "--scene", "studio", "--max-steps",
                 "60", "--noise", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["noise"] is True
    for a in result["agents"]:
        assert a["pose_estimator"] == "scan"  # the classical agents' own
        assert a["pose_error_m"] >= 0 and a["odometry_pose_error_m"] > 0  # the odometry drifts
    assert main(["race", "--agents", "frontier", "random", "--scene", "studio", "--max-steps",
                 "60", "--noise", "--pose-estimator", "none", "--json", str(out)]) == 0
    for a in json.loads(out.read_text())["agents"]:
        assert a["pose_estimator"] == "none"
        assert a["pose_error_m"] == a["odometry_pose_error_m"]  # nothing refines the odometry
    assert main(["race", "--agents", "frontier", "random", "--max-steps", "60",
                 "--json", str(out)]) == 0
    clean = json.loads(out.read_text())
    assert clean["noise"] is False
    assert all(a["pose_estimator"] is None and "pose_error_m" not in a for a in clean["agents"])


def test_lab_race_refuses_a_pose_estimator_without_noise_in_one_line(capsys):
    assert main(["race", "--agents", "frontier", "random", "--pose-estimator", "scan"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--pose-estimator" in err and "--noise" in err
