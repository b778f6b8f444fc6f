"""The comparison table of the README and docs/results.md: every agent, split and condition.

    .venv/bin/python benchmarks/comparison.py --splits val test --episodes 20 \
        --out benchmarks/results

For each split and condition (noise-free; ``--noise`` with the scan matcher for every agent,
``--pose-estimator scan``) one `lab eval` run of every agent on the same episodes (the split's first
``--episodes`` scenes, episode i with seed i), with the paired comparison of the first agent
against each other one. Writes ``comparison_<split>_<condition>.json`` (the `lab eval` JSON)
per run (``--name`` renames them) and prints the markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lab.cli import main as lab

AGENTS = ("nts10", "nts4", "ans", "frontier", "random")
CONDITIONS = {"clean": [], "noise": ["--noise", "--pose-estimator", "scan"]}
COLUMNS = (("coverage_ratio", 3), ("coverage_ratio_500", 3), ("auc_ratio", 3))


def _cell(stat: dict | None, digits: int) -> str:
    return "-" if stat is None else f"{stat['mean']:.{digits}f} ± {stat['se']:.{digits}f}"


def markdown(runs: dict[tuple[str, str], dict]) -> str:
    """One row per (split, condition, agent); the cells are mean ± standard error."""
    lines = ["| split | condition | agent | coverage @1000 | coverage @500 | auc_ratio |",
             "|---|---|---|---|---|---|"]
    for (split, cond), out in runs.items():
        for r in out["rows"]:
            cells = " | ".join(_cell(r.get(k), d) for k, d in COLUMNS)
            lines.append(f"| {split} | {cond} | {r['agent']} | {cells} |")
    lines.append("")
    for (split, cond), out in runs.items():
        for c in out["comparisons"]:
            m = c["coverage_ratio"]
            lines.append(f"- {split}, {cond}: {c['a']} - {c['b']} = {m['diff']:+.3f} ± "
                         f"{m['se']:.3f} at step 1000 ({m['verdict']}), auc_ratio "
                         f"{c['auc_ratio']['diff']:+.3f} ± {c['auc_ratio']['se']:.3f} "
                         f"({c['auc_ratio']['verdict']})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--splits", nargs="+", default=["val", "test"])
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    p.add_argument("--agents", nargs="+", default=list(AGENTS))
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    p.add_argument("--name", default="comparison",
                   help="the JSON files are NAME_<split>_<condition>.json in --out")
    args = p.parse_args(argv)
    runs = {}
    for split in args.splits:
        for cond in args.conditions:
            path = args.out / f"{args.name}_{split}_{cond}.json"
            compare = [x for b in args.agents[1:] for x in ("--compare", args.agents[0], b)]
            code = lab(["eval", "--agents", *args.agents, "--split", split, "--episodes",
                        str(args.episodes), *CONDITIONS[cond], *compare, "--json", str(path)])
            if code:
                return code
            runs[(split, cond)] = json.loads(path.read_text())
    print(markdown(runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
