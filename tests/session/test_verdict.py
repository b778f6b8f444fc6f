"""The race verdict on three counts (coverage at the end, at the middle, auc_ratio), worked
out by hand; and one spelling of the agents' names wherever the session shows them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lab.session.agents import canonical_name
from lab.session.race import TIE_EPS, coverage_at, judge, mid_step, verdict_text


def result(name, label, end, mid, auc, steps=1000):
    return {"name": name, "label": label, "coverage_ratio": end, "mid_coverage_ratio": mid,
            "auc_ratio": auc, "mid_step": 500, "steps": steps}


def test_each_count_names_its_own_winner():
    # frontier ahead at the end by 1.1 points, NTS ahead at step 500 and on auc_ratio
    a = result("frontier", "A", 0.991, 0.80, 0.704)
    b = result("nts10", "B", 0.980, 0.85, 0.746)
    judged = judge([a, b])
    assert judged["winners"] == {"end": "frontier", "mid": "nts10", "auc_ratio": "nts10"}
    assert judged["winner"] == "nts10" and judged["wins"] == [1, 2]
    text = verdict_text([a, b], judged)
    assert "99.1 % at step 1000" in text and "85.0 % at step 500" in text
    assert "auc_ratio 0.746" in text and "at step 1000: frontier" in text
    assert text.endswith("nts10 wins 2 of 3")


def test_differences_within_the_epsilon_are_ties():
    a = result("frontier", "A", 0.990, 0.80, 0.70)
    b = result("random", "B", 0.990 - TIE_EPS / 2, 0.80 + TIE_EPS / 2, 0.70 - 2 * TIE_EPS)
    judged = judge([a, b])
    assert judged["winners"] == {"end": "tie", "mid": "tie", "auc_ratio": "frontier"}
    assert judged["winner"] == "frontier" and judged["wins"] == [1, 0]


def test_one_count_each_and_a_tie_is_a_tie_overall():
    a = result("frontier", "A", 0.99, 0.70, 0.60)
    b = result("random", "B", 0.90, 0.80, 0.60)
    judged = judge([a, b])
    assert judged["winner"] == "tie" and judged["wins"] == [1, 1]
    assert verdict_text([a, b], judged).endswith("a tie")


def test_the_same_agent_twice_is_named_by_its_lane():
    judged = judge([result("frontier", "A", 0.9, 0.5, 0.5), result("frontier", "B", 0.8, 0.4, 0.4)])
    assert judged["winner"] == "frontier (A)"
    assert set(judged["winners"].values()) == {"frontier (A)"}


def test_coverage_at_reads_the_curve_sample_of_that_step():
    curve = np.array([1.0, 2.0, 4.0, 8.0])  # m² after steps 25, 50, 75, 100
    assert coverage_at(curve, 10.0, 50, 25) == pytest.approx(0.2)
    assert coverage_at(curve, 10.0, 60, 25) == pytest.approx(0.2)  # the last sample before
    assert coverage_at(curve, 10.0, 500, 25) == pytest.approx(0.8)  # past the end: the final
    assert coverage_at(curve, 10.0, 10, 25) == 0.0
    assert mid_step(1000, 25) == 500 and mid_step(300, 25) == 150 and mid_step(40, 25) == 25


def test_one_spelling_of_the_shipped_agents_names():
    assert canonical_name("nts-10") == canonical_name("NTS-10") == "nts10"
    assert canonical_name("nts4") == "nts4" and canonical_name("frontier") == "frontier"
    assert canonical_name("my-nts-10-run") == "my-nts-10-run"


def test_an_agent_spelled_nts_dash_10_shows_as_nts10_everywhere(lab_home):
    from lab.baselines import FrontierAgent
    from lab.scenes import load_scene
    from lab.session import Session
    from lab.session.race import Race
    from lab.session.recording import Recording

    class Dashed(FrontierAgent):
        name = "nts-10"

    with Session("studio", agent=Dashed(10), record=True, env_kwargs={"max_steps": 50}) as s:
        assert s.snapshot()["agent"] == s.summary()["agent"] == "nts10"
        while not s.summary()["done"]:
            s.step()
        path = s.last_recording
        assert "nts10" in path.name and "nts-10" not in path.name
        s.open_recording(path)
        assert s.snapshot()["agent"] == "nts10"
    assert Recording(path).summary()["agent"] == "nts10"
    race = Race([Dashed(10), "frontier"], load_scene("studio"), 0,
                env_kwargs={"max_steps": 50})
    try:
        verdict = race.run_to_end()
    finally:
        race.close()
    assert [r["name"] for r in verdict["agents"]] == ["nts10", "frontier"]
    assert "nts-10" not in json.dumps(verdict)
