"""Tune the utility frontier's cost weight on `hard-train` scenes only.

    python benchmarks/tune_utility.py --scenes 6 --json benchmarks/results/utility_tuning.json

Each weight runs on the same episodes (scene i of hard-train, seed i, 1000 steps); the one
with the best mean coverage at step 1000 (auc_ratio breaks ties) is the shipped
`lab.baselines.utility_frontier.LAMBDA`. The nearest frontier runs beside them as the
reference.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lab.baselines import FrontierAgent, UtilityFrontierAgent
from lab.evaluation.evaluate import evaluate

WEIGHTS = (0.0, 0.02, 0.05, 0.1, 0.2)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=6, help="the first N hard-train scenes")
    p.add_argument("--weights", type=float, nargs="+", default=list(WEIGHTS))
    p.add_argument("--max-steps", type=int, default=1000)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    scenes = [f"hard-train-{i}" for i in range(args.scenes)]
    agents = {"frontier": FrontierAgent(10)}
    agents.update({f"utility:lam={w:g}": UtilityFrontierAgent(10, lam=w) for w in args.weights})
    rows = {}
    for name, agent in agents.items():
        res = evaluate(agent, scenes, episodes=1, max_steps=args.max_steps)
        cov = np.array([e["coverage_ratio"] for e in res["episodes"]])
        auc = np.array([e["auc_ratio"] for e in res["episodes"]])
        rows[name] = {"coverage_ratio": cov.tolist(), "auc_ratio": auc.tolist(),
                      "mean_coverage_ratio": float(cov.mean()), "mean_auc_ratio": float(auc.mean())}
        print(f"{name:>20s}  coverage {cov.mean():.3f}  auc {auc.mean():.3f}", flush=True)
    best = max((n for n in rows if n != "frontier"),
               key=lambda n: (rows[n]["mean_coverage_ratio"], rows[n]["mean_auc_ratio"]))
    print(f"best: {best}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"scenes": scenes, "max_steps": args.max_steps,
                                         "rows": rows, "best": best}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
