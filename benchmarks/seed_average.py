"""Trained agents averaged over their training seeds, paired with baselines on the same episodes.

    for s in 0 1; do lab train --seed $s --out runs/recipe/s$s & done; wait
    for s in 0 1; do
      C=runs/recipe/s$s/agent.ckpt
      lab eval --agents $C "$C:num_simulations=1,max_considered=1" utility --split hard-val \
          --episodes 20 --json runs/recipe/hard_s$s.json
    done
    .venv/bin/python benchmarks/seed_average.py runs/recipe/hard_s0.json runs/recipe/hard_s1.json \
        --json benchmarks/results/hard_recipe.json

Each input is one `lab eval` JSON per training seed, all on the same episodes. An NTS agent
spec ``CKPT[:settings]`` (a checkpoint file, or a shipped ``nts10``, with acting settings or
none) is that seed's agent under those settings; the other agents (``utility``, ``frontier``,
...) are baselines, taken from the first file that has them (``--baselines`` files first).
Per settings, each episode's figures are averaged over the seeds, and the paired comparison
(`lab.evaluation.compare.paired`) is taken against every baseline and of the plain settings
(the search as trained) against every other, and with ``--against`` (another recipe's
seed JSONs) of each settings against the same settings of that recipe: "ahead" means by
more than two paired standard errors of the seed-averaged differences.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from lab.evaluation.compare import METRICS, describe, paired, row, table
from lab.evaluation.registry import is_nts


def _split(spec: str) -> tuple[str, str] | None:
    """``"runs/s0/agent.ckpt:num_simulations=1"`` -> (checkpoint, settings); None for a
    baseline."""
    name, _, settings = spec.partition(":")
    return (name, settings) if is_nts(name) else None


def seed_average(results: list[dict]) -> dict:
    """`lab eval` agent results of one agent over several seeds, same episodes -> one result
    whose episode records hold the seed means of every metric."""
    first = results[0]["episodes"]
    for r in results[1:]:
        if [(e["scene"], e["seed"]) for e in r["episodes"]] != [(e["scene"], e["seed"])
                                                               for e in first]:
            raise ValueError("the seeds' runs did not evaluate the same episodes")
    keys = [k for k, _, _ in METRICS if all(k in e for r in results for e in r["episodes"])]
    episodes = [{"scene": e["scene"], "seed": e["seed"],
                 **{k: float(np.mean([r["episodes"][i][k] for r in results])) for k in keys}}
                for i, e in enumerate(first)]
    return {"episodes": episodes}


def _suffix(settings: str) -> str:
    return f" ({settings})" if settings else ""


def _by_settings(runs: list[dict], baselines: dict[str, dict]) -> dict[str, list[dict]]:
    """Each NTS agent's results by its settings, one per run; the baselines go into
    `baselines` (the first run's of each name)."""
    by_settings: dict[str, list[dict]] = {}
    for run in runs:
        for spec, result in run["agents"].items():
            parts = _split(spec)
            if parts is None:
                baselines.setdefault(spec, result)
            else:
                by_settings.setdefault(parts[1], []).append(result)
    return by_settings


def report(paths: list[Path], baseline_paths: list[Path] = (),
           against_paths: list[Path] = (), pairs: list[tuple[str, str]] = ()) -> dict:
    runs = [json.loads(p.read_text()) for p in paths]
    baselines: dict[str, dict] = {}
    # their baselines only (e.g. a utility frontier run elsewhere), never their NTS agents
    _by_settings([json.loads(p.read_text()) for p in baseline_paths], baselines)
    by_settings = _by_settings(runs, baselines)
    reference = _by_settings([json.loads(p.read_text()) for p in against_paths], {})
    if "" not in by_settings:
        raise SystemExit("no plain checkpoint agent (CKPT with no settings) in the inputs")
    label = {s: "trained" + _suffix(s) for s in by_settings}
    averaged = {label[s]: seed_average(rs) for s, rs in by_settings.items()}
    rows = [{**row(label[s], averaged[label[s]]), "seeds": len(rs)}
            for s, rs in by_settings.items()]
    rows += [row(name, r) for name, r in baselines.items()]
    comparisons = [paired(a, averaged[a], b, baselines[b]) for a in averaged for b in baselines]
    plain = label[""]
    comparisons += [paired(plain, averaged[plain], a, averaged[a]) for a in averaged if a != plain]
    for a, b in pairs:  # --compare: two settings of the same seeds
        missing = [s for s in (a, b) if s not in label]
        if missing:
            raise SystemExit(f"--compare: no agent with the settings {missing[0]!r} in the inputs")
        comparisons.append(paired(label[a], averaged[label[a]], label[b], averaged[label[b]]))
    # --against: another recipe's seeds, each settings' seed mean against theirs
    comparisons += [paired(label[s], averaged[label[s]], "against" + _suffix(s),
                           seed_average(reference[s])) for s in by_settings if s in reference]
    per_seed = {label[s]: [round(float(np.mean([e["coverage_ratio"] for e in r["episodes"]])), 5)
                           for r in rs] for s, rs in by_settings.items()}
    return {"inputs": [str(p) for p in paths], "baseline_inputs": [str(p) for p in baseline_paths],
            "against_inputs": [str(p) for p in against_paths],
            "commands": [r.get("command") for r in runs],
            "seeds": len(by_settings[""]), "rows": rows, "comparisons": comparisons,
            "per_seed_coverage_ratio": per_seed}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="one lab eval JSON per training seed")
    p.add_argument("--baselines", nargs="+", type=Path, default=[],
                   help="lab eval JSONs on the same episodes whose baselines (not their NTS "
                   "agents) to pair with")
    p.add_argument("--against", nargs="+", type=Path, default=[],
                   help="lab eval JSONs of another recipe's training seeds on the same "
                   "episodes: each settings' seed mean is paired with theirs")
    p.add_argument("--compare", nargs=2, action="append", default=[], metavar=("A", "B"),
                   help="also pair the settings A with the settings B (e.g. "
                   "utility_prior=1 \"utility_prior=1,num_simulations=1,max_considered=1\"; "
                   "'' is the plain checkpoint); repeatable")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    out = {"command": shlex.join(["python", "benchmarks/seed_average.py", *sys.argv[1:]]),
           **report(args.runs, args.baselines, args.against, [tuple(c) for c in args.compare])}
    print(table(out["rows"]))
    for c in out["comparisons"]:
        print("-", describe(c))
    print("per seed, coverage @1000:", out["per_seed_coverage_ratio"])
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
