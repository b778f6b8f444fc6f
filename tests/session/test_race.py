"""Races: two agents, two envs, lockstep by decision or by env step, a verdict."""

from __future__ import annotations

import numpy as np
import pytest

from lab.session import SessionError
from lab.session.race import Race, auc_ratio, race_agent


@pytest.fixture(scope="module")
def studio():
    from lab.scenes import load_scene

    return load_scene("studio")


def test_frontier_against_random_gives_two_independent_curves_and_a_winner(studio):
    race = Race(["frontier", "random"], studio, seed=1, mode="step", env_kwargs={"max_steps": 300})
    try:
        ticks = 0
        while not race.done:
            before = [lane.episode.steps for lane in race.lanes]
            race.step()
            after = [lane.episode.steps for lane in race.lanes]
            # by env step: only a lane that was not ahead moved
            assert all(a == b for a, b, s in zip(after, before, before) if s > min(before))
            ticks += 1
        verdict = race.verdict()
    finally:
        race.close()
    a, b = verdict["agents"]
    assert (a["name"], b["name"]) == ("frontier", "random")
    for r in (a, b):
        curve = np.asarray(r["curve"])
        assert curve.size == 300 // 25 and np.all(np.diff(curve) >= 0)
        assert r["steps"] == 300 and 0 < r["coverage_ratio"] <= 1
        assert r["auc_ratio"] == pytest.approx(auc_ratio(curve, studio.explorable_m2))
    assert a["curve"] != b["curve"]  # each lane has its own env and coverage
    assert race.lanes[0].episode.env is not race.lanes[1].episode.env
    for r in (a, b):  # the middle of a 300-step episode is step 150, curve sample 6
        assert r["mid_step"] == 150
        assert r["mid_coverage_ratio"] == pytest.approx(r["curve"][5] / studio.explorable_m2)
    for key, count in (("coverage_ratio", "end"), ("mid_coverage_ratio", "mid"),
                       ("auc_ratio", "auc_ratio")):
        best = max((a, b), key=lambda r: r[key])
        assert verdict["winners"][count] in (best["name"], "tie")
    assert verdict["winner"] in ("frontier", "random", "tie")
    assert verdict["winner"] in verdict["text"]


def test_lockstep_by_decision_moves_both_lanes(studio):
    race = Race(["frontier", "frontier"], studio, seed=0, mode="decision")
    try:
        assert race.step() == ["A", "B"]
        snap = race.snapshot()
    finally:
        race.close()
    assert [v["decisions"] for v in snap["lanes"]] == [1, 1]
    # the same agent from the same start drives the same way in its own env
    np.testing.assert_array_equal(snap["lanes"][0]["pose"], snap["lanes"][1]["pose"])
    assert snap["verdict"] is None and not snap["done"]


def test_bad_race_requests_are_refused(studio, tmp_path):
    with pytest.raises(SessionError, match="unknown race agent"):
        Race(["frontier", "alphazero"], studio)
    with pytest.raises(SessionError, match="two agents"):
        Race(["frontier"], studio)
    with pytest.raises(SessionError, match="mode"):
        Race(["frontier", "random"], studio, mode="sometimes")
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(SessionError, match="bad.ckpt"):
        race_agent(str(bad))


def test_session_race_is_recorded_when_the_session_records(lab_home):
    from lab.baselines import FrontierAgent
    from lab.session import Session

    with Session(
        "studio", agent=FrontierAgent(10), seed=0, record=True, env_kwargs={"max_steps": 60}
    ) as s:
        seen = []
        s.subscribe(seen.append)
        race = s.start_race(["frontier", "random"])
        assert s.race is race and race.scene.name == "studio"
        verdict = race.run_to_end()
        assert "race" in seen and verdict["winner"]
        assert len(race.recordings) == 2 and all(p.is_file() for p in race.recordings)
        assert {p.parent for p in race.recordings} == {lab_home / "recordings"}
        s.stop_race()
        assert s.race is None


def test_each_lane_gets_its_own_env_arguments(studio):
    race = Race(["frontier", "random"], studio, seed=1, mode="step",
                env_kwargs={"max_steps": 40},
                lane_env_kwargs=[{"noise": True, "pose_estimator": True}, {}])
    try:
        a, b = (lane.episode.env.unwrapped for lane in race.lanes)
        assert a.noise_model is not None and a.pose_estimator is True
        assert b.noise_model is None and b.max_steps == a.max_steps == 40
    finally:
        race.close()
    with pytest.raises(SessionError, match="one dict per lane"):
        Race(["frontier", "random"], studio, lane_env_kwargs=[{}])
