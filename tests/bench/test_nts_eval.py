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
