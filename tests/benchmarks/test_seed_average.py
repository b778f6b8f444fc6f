"""benchmarks/seed_average.py: seed means per episode, paired with the baselines and with
another recipe's seeds."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))


def _result(covers):
    return {"episodes": [{"scene": f"hard-val-{i}", "seed": i, "coverage_ratio": c,
                          "coverage_ratio_500": c / 2, "auc_ratio": c / 3}
                         for i, c in enumerate(covers)]}


def test_seeds_are_averaged_per_episode_and_paired(tmp_path):
    import seed_average

    util = [0.5, 0.6, 0.7, 0.4]
    s0, s1 = [0.6, 0.7, 0.8, 0.6], [0.7, 0.6, 0.9, 0.5]
    p0, p1 = [0.5, 0.6, 0.7, 0.5], [0.6, 0.6, 0.8, 0.4]
    files = []
    for k, (search, prior) in enumerate(((s0, p0), (s1, p1))):
        c = f"runs/s{k}/agent.ckpt"
        agents = {c: _result(search), f"{c}:num_simulations=1": _result(prior)}
        if k == 0:
            agents["utility"] = _result(util)
        files.append(tmp_path / f"s{k}.json")
        files[-1].write_text(json.dumps({"command": f"lab eval {k}", "agents": agents}))
    out = seed_average.report(files)
    assert out["seeds"] == 2
    rows = {r["agent"]: r for r in out["rows"]}
    assert rows["trained"]["seeds"] == 2 and rows["utility"]["episodes"] == 4
    assert rows["trained"]["coverage_ratio"]["mean"] == pytest.approx(np.mean(s0 + s1))
    by = {(c["a"], c["b"]): c["coverage_ratio"] for c in out["comparisons"]}
    d = (np.add(s0, s1) / 2) - util
    assert by[("trained", "utility")]["diff"] == pytest.approx(d.mean(), abs=1e-5)
    assert by[("trained", "utility")]["se"] == pytest.approx(d.std(ddof=1) / 2, abs=1e-5)
    d = (np.add(s0, s1) - np.add(p0, p1)) / 2
    assert by[("trained", "trained (num_simulations=1)")]["diff"] == pytest.approx(d.mean(),
                                                                                 abs=1e-5)
    assert out["per_seed_coverage_ratio"]["trained"] == [pytest.approx(np.mean(s0)),
                                                         pytest.approx(np.mean(s1))]
    # --baselines: another run's baselines, never its NTS agents
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"agents": {"nts10": _result(util), "frontier": _result(util)}}))
    with_other = seed_average.report(files, [other])
    assert {r["agent"] for r in with_other["rows"]} == {r["agent"] for r in out["rows"]} | {
        "frontier"}
    assert with_other["per_seed_coverage_ratio"] == out["per_seed_coverage_ratio"]
    # --against: another recipe's seeds, each settings paired with the same settings there
    r0, r1 = [0.5, 0.5, 0.6, 0.6], [0.4, 0.7, 0.6, 0.4]
    ref = []
    for k, covers in enumerate((r0, r1)):
        c = f"runs/ref{k}/agent.ckpt"
        ref.append(tmp_path / f"ref{k}.json")
        ref[-1].write_text(json.dumps({"agents": {c: _result(covers)}}))
    against = {(c["a"], c["b"]): c["coverage_ratio"]
               for c in seed_average.report(files, against_paths=ref)["comparisons"]}
    d = (np.add(s0, s1) - np.add(r0, r1)) / 2
    assert against[("trained", "against")]["diff"] == pytest.approx(d.mean(), abs=1e-5)
    assert against[("trained", "against")]["se"] == pytest.approx(d.std(ddof=1) / 2, abs=1e-5)
    assert not any(b.startswith("against") for a, b in by)  # only with --against
    assert ("trained (num_simulations=1)", "against (num_simulations=1)") not in against
    # --compare: two settings of the same seeds, e.g. a setting's search against its prior
    pairs = {(c["a"], c["b"]): c["coverage_ratio"] for c in seed_average.report(
        files, pairs=[("num_simulations=1", "")])["comparisons"]}
    d = (np.add(p0, p1) - np.add(s0, s1)) / 2
    assert pairs[("trained (num_simulations=1)", "trained")]["diff"] == pytest.approx(d.mean(),
                                                                                     abs=1e-5)
    with pytest.raises(SystemExit, match="max_considered=1"):
        seed_average.report(files, pairs=[("", "max_considered=1")])
    bad = json.loads(files[1].read_text())
    bad["agents"]["runs/s1/agent.ckpt"]["episodes"][0]["seed"] = 9
    files[1].write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="same episodes"):
        seed_average.report(files)
