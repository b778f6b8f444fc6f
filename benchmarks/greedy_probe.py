"""What limits a trained agent's greedy policy? Trains `fit`'s defaults (Acrobot and the 50,000-step
schedule of `classic_control.py` unless --task, --budget or --set say otherwise) until the
first evaluation at or past --stop env steps, keeping the parameters of every evaluation. Then,
per kept evaluation, 20 greedy episodes (30 simulations, fresh seeds): their mean and how the
decisions spread over the actions; and for the last one and the best one, the greedy mean with
each of --sims simulation counts.

    .venv/bin/python benchmarks/greedy_probe.py --seed 0 --stop 15000 \
        --json benchmarks/classic_s13/greedy_probe_s0.json
    .venv/bin/python benchmarks/greedy_probe.py --task CartPole-v1 --budget 15000 --stop 15000 \
        --eval-every 1000 --set train.consistency_weight=2.0 \
        --json benchmarks/classic_s14/greedy_probe_cp_cons2_s0.json

If more simulations do not raise the mean, the learnt model, not the search, limits; a top
action share near 1 in a failed evaluation means the greedy policy collapsed onto one action.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import gymnasium as gym
import jax
import numpy as np

from lab.agent import MuZeroModel, TrainControl, evaluate, fit
from lab.agent.actor import Actor, make_vector_env

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cartpole import parse_overrides
from classic_control import BUDGET, EVAL_EPISODES, EVAL_EVERY, configs

TASK = "Acrobot-v1"


def greedy_episodes(
    model, params, episodes: int, seed: int, task: str = TASK
) -> tuple[list[float], np.ndarray, list]:
    """Returns, the decisions' action counts [A] and the final observations of `episodes`
    greedy episodes (one per env)."""
    envs = make_vector_env(lambda: gym.make(task), episodes)
    actor = Actor(model, envs, seed=seed, record=True)
    returns, counts = [None] * episodes, np.zeros(model.config.num_actions, np.int64)
    finals: list = [None] * episodes
    rng = jax.random.PRNGKey(seed)
    try:
        while any(r is None for r in returns):
            rng, key = jax.random.split(rng)
            for ep, end in zip(actor.step(params, key, temperature=0.0, dirichlet_fraction=0.0),
                               actor.finished):
                if returns[end.env] is None:
                    returns[end.env] = end.ret
                    counts += np.bincount(ep.actions, minlength=len(counts))
                    finals[end.env] = jax.tree_util.tree_map(lambda x: np.asarray(x)[-1], ep.obs)
    finally:
        envs.close()
    return returns, counts, finals


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default=TASK)
    p.add_argument("--budget", type=int, default=BUDGET,
                   help="max_env_steps (the schedules' length)")
    p.add_argument("--eval-every", type=int, default=EVAL_EVERY)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="S.F=V")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--stop", type=int, default=15_000, help="env steps to train for")
    p.add_argument("--sims", type=int, nargs="+", default=[2, 10, 30, 100, 300])
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    task = args.task
    model_cfg, search_cfg, train_cfg = configs(task, args.seed, args.budget,
                                               parse_overrides(args.overrides), args.eval_every)
    train_cfg = dataclasses.replace(train_cfg, solve_score=None)
    control = TrainControl()
    latest: list = [None]
    kept: list[tuple[dict, object]] = []

    def on_metrics(record: dict) -> None:
        # An evaluation before fit's first published parameters (--eval-every below the
        # warm-up) has nothing to keep.
        if "eval_mean" in record and latest[0] is not None:
            kept.append(({k: record[k] for k in ("env_steps", "eval_mean")}, latest[0]))
            if record["env_steps"] >= args.stop:
                control.stop()

    model = MuZeroModel(model_cfg, search_cfg)
    fit(model, lambda: gym.make(task), train_cfg, progress=False, on_metrics=on_metrics,
        on_params=lambda params: latest.__setitem__(0, params), control=control)
    rows = []
    for record, params in kept:
        returns, counts, finals = greedy_episodes(model, params, EVAL_EPISODES, seed=10_000,
                                                  task=task)
        row = {**record, "greedy_mean": float(np.mean(returns)),
               "action_shares": (counts / counts.sum()).round(3).tolist(),
               "top_action_share": round(float(counts.max() / counts.sum()), 3)}
        if all(isinstance(f, np.ndarray) for f in finals):
            # Where the episodes end: e.g. CartPole's cart position (|x| > 2.4 leaves the
            # track) against its pole angle (|theta| > 0.21 falls).
            row["final_obs_abs_mean"] = np.abs(np.stack(finals)).mean(0).round(3).tolist()
        rows.append(row)
        print(json.dumps(row), flush=True)
    best = max(range(len(kept)), key=lambda i: kept[i][0]["eval_mean"])
    sweeps = []
    for name, i in (("best", best), ("last", len(kept) - 1)):
        for sims in args.sims:
            returns = evaluate(model, kept[i][1], lambda: gym.make(task), EVAL_EPISODES,
                               search=dataclasses.replace(search_cfg, num_simulations=sims))
            row = {"params": name, "env_steps": kept[i][0]["env_steps"], "simulations": sims,
                   "mean": float(np.mean(returns)), "min": float(np.min(returns))}
            sweeps.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        args.json.write_text(json.dumps({"task": task, "seed": args.seed, "stop": args.stop,
                                         "budget": args.budget, "overrides": args.overrides,
                                         "evaluations": rows, "simulations": sweeps}, indent=1))


if __name__ == "__main__":
    main()
