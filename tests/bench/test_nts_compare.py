"""benchmarks/nts_compare.py: the paired comparison of two results over the same episodes."""

import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))


def _result(path: Path, agents: dict[str, list[float]], suite: str = "val") -> Path:
    eps = {name: {"result": {"episodes": [
        {"scene": f"val-{i}", "seed": i, "coverage_ratio": c, "auc_ratio": c / 2}
        for i, c in enumerate(cov)]}} for name, cov in agents.items()}
    path.write_text(json.dumps({"suites": {suite: eps}}))
    return path


def test_paired_figures_by_hand(tmp_path, capsys):
    import nts_compare

    f = _result(tmp_path / "r.json", {"nts10": [0.9, 1.0, 0.8, 0.95], "frontier": [1.0, 1.0, 0.7, 0.9]})
    assert nts_compare.main([f"{f}:nts10", f"{f}:frontier", "--first", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 4 and out["a"] == 0.9125 and out["b"] == 0.9
    assert out["paired"] == 0.0125  # differences -0.1, 0, 0.1, 0.05
    assert out["paired_se"] == pytest.approx(round(0.0853912 / 2, 4))
    assert (out["a_ahead"], out["a_behind"]) == (2, 1)
    assert out["behind"] == [["val-0", 0.9, 1.0]]
    assert out["first_2"] == [0.95, 1.0] and out["rest"] == [0.875, 0.8]
    assert out["headroom"] == 0.1  # 1 - 0.9: no agent could be further ahead of frontier
    assert out["auc_ratio"] == pytest.approx([0.45625, 0.45], abs=1e-4)


def test_refuses_different_episodes_and_ambiguous_names(tmp_path):
    import nts_compare

    a = _result(tmp_path / "a.json", {"nts10": [0.9, 1.0]})
    b = _result(tmp_path / "b.json", {"nts10": [0.9, 1.0, 0.8]})
    with pytest.raises(SystemExit, match="not the same episodes"):
        nts_compare.main([str(a), str(b)])
    two = _result(tmp_path / "two.json", {"nts10": [0.9], "frontier": [1.0]})
    with pytest.raises(SystemExit, match="several agents"):
        nts_compare.main([str(two), str(a)])


def test_episodes_pairs_a_short_run_with_a_longer_ones_first_episodes(tmp_path, capsys):
    import nts_compare

    a = _result(tmp_path / "a.json", {"nts10": [0.9, 1.0]})
    b = _result(tmp_path / "b.json", {"frontier": [1.0, 0.9, 0.1]})
    assert nts_compare.main([str(a), str(b), "--episodes", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 2 and out["b"] == 0.95 and out["paired"] == 0.0
    with pytest.raises(SystemExit, match="only 2"):
        nts_compare.main([str(a), str(b), "--episodes", "3"])
