"""Two agents' `benchmarks/nts_eval.py` results compared episode by episode (the same scenes).

    .venv/bin/python benchmarks/nts_compare.py benchmarks/nts_runs/eval_s17/val50.json:nts10 \
        benchmarks/nts_runs/eval_s17/val50.json:frontier --first 20

Each side is ``JSON[:AGENT]`` (the agent may be left out when the file holds one); with several
suites in a file, ``--suite`` picks one. Prints, as JSON: each side's mean coverage ratio at the
end and auc_ratio, the paired difference A - B with its standard error, how many scenes A is
ahead or behind by more than `--margin` (and those behind: scene, A, B), the same means
over the first `--first` episodes and over the rest, and `headroom`: 1 - B's mean, the largest
A - B any agent could reach, since a coverage ratio is at most 1. ``--episodes N`` compares
only the first N episodes of each side (a 20-episode run against a 50-episode one's first 20).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _episodes(ref: str, suite: str | None) -> list[dict]:
    path, _, agent = ref.partition(":")
    suites = json.loads(Path(path).read_text())["suites"]
    if suite is None:
        if len(suites) != 1:
            raise SystemExit(f"{path}: several suites ({', '.join(suites)}); pick one with --suite")
        (agents,) = suites.values()
    else:
        agents = suites[suite]
    if not agent:
        if len(agents) != 1:
            raise SystemExit(f"{path}: several agents ({', '.join(agents)}); name one as {path}:AGENT")
        (agent,) = agents
    return agents[agent]["result"]["episodes"]


def compare(a: list[dict], b: list[dict], first: int = 20, margin: float = 0.005) -> dict:
    """The paired comparison of two episode lists over the same scenes and seeds."""
    if [(e["scene"], e["seed"]) for e in a] != [(e["scene"], e["seed"]) for e in b]:
        raise SystemExit("the two results are not the same episodes (scenes and seeds)")
    ca = np.array([e["coverage_ratio"] for e in a])
    cb = np.array([e["coverage_ratio"] for e in b])
    d = ca - cb

    def mean(x):
        return round(float(x.mean()), 4) if len(x) else None

    out = {"episodes": len(d), "a": mean(ca), "b": mean(cb), "paired": mean(d),
           "paired_se": round(float(d.std(ddof=1) / np.sqrt(len(d))), 4) if len(d) > 1 else None,
           "a_ahead": int((d > margin).sum()), "a_behind": int((d < -margin).sum()),
           "behind": [[e["scene"], round(float(x), 3), round(float(y), 3)]
                      for e, x, y, z in zip(a, ca, cb, d) if z < -margin],
           f"first_{first}": [mean(ca[:first]), mean(cb[:first])],
           "rest": [mean(ca[first:]), mean(cb[first:])],
           "headroom": round(1.0 - float(cb.mean()), 4)}
    if all("auc_ratio" in e for e in a + b):
        out["auc_ratio"] = [round(float(np.mean([e["auc_ratio"] for e in x])), 4) for x in (a, b)]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", help="JSON[:AGENT]")
    p.add_argument("b", help="JSON[:AGENT]")
    p.add_argument("--suite", default=None)
    p.add_argument("--first", type=int, default=20)
    p.add_argument("--margin", type=float, default=0.005)
    p.add_argument("--episodes", type=int, default=None,
                   help="compare only the first N episodes of each side")
    args = p.parse_args(argv)
    a, b = _episodes(args.a, args.suite), _episodes(args.b, args.suite)
    if args.episodes is not None:
        if min(len(a), len(b)) < args.episodes:
            raise SystemExit(f"--episodes {args.episodes}: a side has only {min(len(a), len(b))}")
        a, b = a[:args.episodes], b[:args.episodes]
    out = compare(a, b, args.first, args.margin)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
