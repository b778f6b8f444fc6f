"""benchmarks/nts_eval.py evaluates on the split it is given."""

import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))


def test_nts_eval_runs_on_the_split_it_is_given(tmp_path):
    import json

    import nts_eval

    out = tmp_path / "t.json"
    assert nts_eval.main(["--agents", "random", "--episodes", "1", "--split", "test",
                          "--json", str(out)]) == 0
    suites = json.loads(out.read_text())["suites"]
    assert list(suites) == ["test"]
    assert suites["test"]["random"]["result"]["episodes"][0]["scene"] == "test-0"


def test_nts_eval_hands_the_temperature_and_search_to_the_nts_agent():
    import nts_eval

    agent = nts_eval._agent("nts10", None, None, {"max_considered": 2}, temperature=0.25)
    assert agent.temperature == 0.25 and agent.cfg.max_considered == 2
    assert nts_eval._agent("nts10", None, None).temperature == 0.0  # greedy unless asked


def test_nts_eval_hands_the_planner_map_and_clear_ratio_on(tmp_path, monkeypatch):
    import importlib
    import json

    import nts_eval

    ev = importlib.import_module("lab.evaluation.evaluate")  # the package exports the function

    assert nts_eval._agent("nts10", None, None, planner_map="predicted").planner_map == "predicted"
    assert nts_eval._agent("nts10", None, None).planner_map == "sensor"
    seen = []

    class Env(ev.ExplorationEnv):
        def __init__(self, *a, **kw):
            seen.append(kw.get("map_clear_ratio"))
            super().__init__(*a, **kw)

    monkeypatch.setattr(ev, "ExplorationEnv", Env)
    out = tmp_path / "t.json"
    assert nts_eval.main(["--agents", "random", "--episodes", "1", "--noise", "--clear-ratio", "2",
                          "--json", str(out)]) == 0
    assert seen == [2]
    assert list(json.loads(out.read_text())["suites"]) == ["val, noise, map clear ratio 2"]
