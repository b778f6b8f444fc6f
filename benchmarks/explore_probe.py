"""How often `lab.agent.explore`'s flat-time exploration reaches a sparse goal, with no learning.

    .venv/bin/python benchmarks/explore_probe.py --json benchmarks/explore_probe.json

One Explorer held at the full flat rate (as an actor is while every return is its worst) plays
--episodes episodes of each task, the search's action never used, for each seed and scheme:
  options  ez-greedy options, zeta(2) durations (explore_flat_policy="options"),
  fresh    a new random linear policy every episode (elites off),
  elites   the default: half the episodes replay a kept policy that beat the worst, with noise.
Reports the share of episodes that reach the goal (terminate) in the first and second half.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from lab.agent import SearchConfig, explore

WORST = {"MountainCar-v0": -200.0, "Acrobot-v1": -500.0}  # the return of a timed-out episode
SCHEMES = {
    "options": (SearchConfig(explore_flat_policy="options"), explore.ELITES),
    "fresh": (SearchConfig(), 0),
    "elites": (SearchConfig(), explore.ELITES),
}


def goals(task: str, scheme: str, episodes: int, seed: int) -> list[int]:
    """1 per episode that reached the goal, 0 per timeout."""
    search, elites = SCHEMES[scheme]
    kept, explore.ELITES = explore.ELITES, elites
    env = gym.make(task)
    ex = explore.Explorer(int(env.action_space.n), seed, range(1))
    ex.flat_rate = lambda s: 1.0  # held flat: the probe measures exploration, not the fade
    ex.worst = WORST[task]
    out = []
    try:
        for ep in range(episodes):
            obs, _ = env.reset(seed=seed * 10_000 + ep)
            ex.new_episodes([0])
            done, ret = False, 0.0
            while not done:
                a = ex(np.zeros(1, int), None, search, 1.0, obs=np.asarray(obs)[None])
                obs, r, term, trunc, _ = env.step(int(a[0]))
                done, ret = term or trunc, ret + float(r)
            ex.observe([ret], envs=[0])
            out.append(int(term))
    finally:
        env.close()
        explore.ELITES = kept
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tasks", nargs="+", default=list(WORST))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    rows = []
    for task in a.tasks:
        for scheme in SCHEMES:
            for seed in a.seeds:
                g = goals(task, scheme, a.episodes, seed)
                h = a.episodes // 2
                row = {"task": task, "scheme": scheme, "seed": seed,
                       "goal_share_first_half": sum(g[:h]) / h,
                       "goal_share_second_half": sum(g[h:]) / (a.episodes - h)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    if a.json:
        a.json.write_text(json.dumps({"episodes": a.episodes, "runs": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
