"""Does an untrained model's search collapse on one action? Visit counts over many states.

    .venv/bin/python benchmarks/search_collapse.py --task Acrobot-v1 --floors 0 0.01 0.05 \
        --json benchmarks/search_collapse.json

fit's default model (`ModelConfig`, `SearchConfig`: MuZero pUCT, 30 simulations), freshly
initialised for each seed, searches from --states states of a random-policy rollout with
no root noise. Per q_floor (`SearchConfig.q_floor`): the mean share of simulations that go
to each state's most visited action, and the share of states whose most visited action is
the overall most common one (1.0 = the same action everywhere: the collapse, unless the
visits are even), and the share of states whose visits are even (all within 1).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import jax
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig


def states(task: str, n: int, seed: int) -> np.ndarray:
    env = gym.make(task)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    while len(out) < n:
        out.append(np.asarray(obs, np.float32))
        obs, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.stack(out)


def measure(task: str, floor: float, n: int, seed: int) -> dict:
    a = gym.make(task).action_space.n
    model = MuZeroModel(ModelConfig(num_actions=a), SearchConfig(q_floor=floor))
    obs = states(task, n, seed)
    params = model.init(jax.random.PRNGKey(seed), obs[:1])
    out = model.plan(params, jax.random.PRNGKey(seed + 1), obs, temperature=0.0,
                     dirichlet_fraction=0.0)
    visits = np.asarray(out.tree.children_visits[:, 0])  # [n, A]
    top = visits.argmax(-1)
    common = np.bincount(top, minlength=a).argmax()
    return {"task": task, "q_floor": floor, "seed": seed, "states": n,
            "top_visit_share": float((visits.max(-1) / visits.sum(-1)).mean()),
            "same_top_action_share": float((top == common).mean()),
            "even_share": float((visits.max(-1) - visits.min(-1) <= 1).mean()),  # ties
            "mean_visits": visits.mean(0).round(2).tolist()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="Acrobot-v1")
    p.add_argument("--floors", type=float, nargs="+", default=[0.0, 0.01, 0.05])
    p.add_argument("--states", type=int, default=64)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--json", default=None)
    args = p.parse_args()
    rows = [measure(args.task, f, args.states, s) for f in args.floors for s in args.seeds]
    for r in rows:
        print(json.dumps(r))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
