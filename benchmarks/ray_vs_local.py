"""The Ray path learns like the local one: the loss of the first 20 updates on fixed seeds.

For each seed, `fit` trains CartPole-v1 with the toolkit's defaults twice: acting in the
learner's thread (`LocalActing`, 2E envs) and on two Ray actors of E envs each (the same env
ids, so the same reset seeds; the search keys and the interleaving differ). The learner, the
replay seed and the warm-up are the same. Every update is logged; the figure is the mean
loss over updates 1-20, and "noise" is the spread of that figure over the seeds of the local
path. The Ray path is within noise when |mean(ray) - mean(local)| <= 2 * std(local).

    .venv/bin/python benchmarks/ray_vs_local.py --seeds 0 1 2 --json benchmarks/ray_vs_local.json
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import time

import gymnasium as gym
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit

UPDATES = 20


def first_losses(seed: int, ray: bool, envs_per_actor: int, warmup: int) -> list[float]:
    """Losses of updates 1..UPDATES of one fit run (stopped right after them)."""
    model = MuZeroModel(ModelConfig(num_actions=2), SearchConfig())
    replay_ratio = TrainConfig().replay_ratio
    steps = warmup + int(np.ceil(UPDATES / replay_ratio)) + 4 * envs_per_actor
    cfg = TrainConfig(max_env_steps=steps, warmup_env_steps=warmup, eval_every=10**9,
                      log_every=10**9, log_every_updates=1, seed=seed,
                      num_envs=envs_per_actor if ray else 2 * envs_per_actor)
    losses: list[float] = []

    def on_metrics(record: dict) -> None:
        if record.get("kind") == "update" and len(losses) < UPDATES:
            losses.append(float(record["loss"]))

    fit(model, functools.partial(gym.make, "CartPole-v1"), cfg, progress=False,
        on_metrics=on_metrics, actors=2 if ray else 1)
    return losses


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--envs-per-actor", type=int, default=4)
    p.add_argument("--warmup", type=int, default=400, help="env steps before the first update")
    p.add_argument("--json", default=None)
    a = p.parse_args()
    t0 = time.perf_counter()
    rows = []
    for seed in a.seeds:
        for ray in (False, True):
            losses = first_losses(seed, ray, a.envs_per_actor, a.warmup)
            rows.append({"seed": seed, "path": "ray" if ray else "local",
                         "mean_loss_first_20": float(np.mean(losses)), "losses": losses})
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "losses"}), flush=True)
    local = np.array([r["mean_loss_first_20"] for r in rows if r["path"] == "local"])
    ray_ = np.array([r["mean_loss_first_20"] for r in rows if r["path"] == "ray"])
    noise = float(np.std(local, ddof=1)) if len(local) > 1 else float("nan")
    out = {
        "local_mean": float(local.mean()), "local_std": noise, "ray_mean": float(ray_.mean()),
        "ray_std": float(np.std(ray_, ddof=1)) if len(ray_) > 1 else float("nan"),
        "difference": float(ray_.mean() - local.mean()),
        "within_noise": bool(abs(ray_.mean() - local.mean()) <= 2 * noise),
        "per_seed_difference": (ray_ - local).tolist(),
        "seeds": a.seeds, "envs_per_actor": a.envs_per_actor, "warmup_env_steps": a.warmup,
        "wall_s": round(time.perf_counter() - t0, 1),
        "load_average": [round(x, 2) for x in os.getloadavg()], "rows": rows,
    }
    text = json.dumps(out, indent=1)
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
