"""Is the search or the prior the limit? An NTS checkpoint with its search and with the prior
alone (1 simulation over 1 considered goal: the prior's argmax), on the same `val` episodes.

    .venv/bin/python benchmarks/nts_prior_check.py RUN/agent.ckpt [--episodes 6]
"""

from __future__ import annotations

import argparse

from lab.evaluation import evaluate
from lab.nts import make_agent

SETTINGS = {"search": None, "prior_only": {"num_simulations": 1, "max_considered": 1}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoint")
    p.add_argument("--episodes", type=int, default=6)
    args = p.parse_args()
    for name, search in SETTINGS.items():
        agent = make_agent(checkpoint=args.checkpoint, goals=None, search=search)
        r = evaluate(agent, "val", episodes=args.episodes, seed=0)
        print(name, round(r["mean_coverage_ratio"], 3),
              [round(e["coverage_ratio"], 2) for e in r["episodes"]], flush=True)


if __name__ == "__main__":
    main()
