"""benchmarks/oracle_lookahead.py: goals tried in copies of the simulator leave the episode as
it was, and the goal it picks covers what its trial said."""

import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))


def test_pick_takes_the_largest_gain_and_the_prior_order_among_equals():
    from oracle_lookahead import pick

    assert pick(np.array([0.1, 0.5, 0.2])) == 1
    assert pick(np.array([0.3, 0.1, 0.3])) == 0


@pytest.mark.slow
def test_trials_do_not_touch_the_episode_and_predict_the_chosen_goal():
    from oracle_lookahead import OracleLookahead

    from lab.env import ExplorationEnv

    agent = OracleLookahead(k=3)
    env = agent.env = ExplorationEnv(["hard-val"], goals=agent.goals, max_steps=80,
                                     **agent.env_kwargs)
    obs, info = env.reset(seed=0)
    agent.reset(obs, info, seed=0)
    trials: dict[int, float] = {}
    gain = agent._gain
    agent._gain = lambda a, before: trials.setdefault(a, gain(a, before))
    for _ in range(2):
        steps, covered = int(info["steps"]), float(info["coverage_m2"])
        trials.clear()
        action = agent.act(obs, info).action
        # three goals tried, none of them in the episode itself
        assert len(trials) == 3 and env.sim.steps == steps and env.sim.coverage_m2 == covered
        assert trials[action] == max(trials.values())
        obs, _, _, truncated, info = env.step(action)
        assert float(info["coverage_m2"]) - covered == pytest.approx(trials[action], abs=1e-9)
        assert not truncated
    assert agent.counts["decisions"] == 2


def test_report_averages_the_seeds_per_episode_and_pairs_every_agent(tmp_path):
    import json

    from oracle_lookahead import report

    def result(covers):
        return {"episodes": [{"scene": f"hard-val-{i}", "seed": i, "coverage_ratio": c,
                              "coverage_ratio_500": c / 2, "auc_ratio": c / 3}
                             for i, c in enumerate(covers)], "counts": {"decisions": 3}}

    paths = []
    for name, covers in (("a", [0.8, 0.6, 0.9]), ("b", [0.6, 0.6, 0.7])):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps({"agents": {"oracle": result(covers)}}))
    evals = tmp_path / "eval.json"
    evals.write_text(json.dumps({"agents": {"utility": result([0.5, 0.7, 0.6]),
                                            "nts10": result([0.7, 0.6, 0.8])}}))
    out = report(paths, [evals])
    assert out["rows"][0]["coverage_ratio"]["mean"] == pytest.approx((0.7 + 0.6 + 0.8) / 3)
    by_b = {c["b"]: c["coverage_ratio"] for c in out["comparisons"]}
    assert set(by_b) == {"utility", "nts10"}
    assert by_b["utility"]["diff"] == pytest.approx((0.2 - 0.1 + 0.2) / 3)
    assert by_b["nts10"]["diff"] == pytest.approx(0.0)
    assert len(out["counts"]) == 2
