"""CartPole-v1 with lab.agent: environment steps until a greedy evaluation averages >= 475.

    nice -n 5 .venv/bin/python benchmarks/cartpole.py --seed 0 --json benchmarks/cartpole_seed0.json

Solved = the mean return of 20 greedy episodes (fresh seeds, no root noise, temperature 0)
reaches 475; evaluations run every --eval-every environment steps. Writes a learning-curve
PNG beside the JSON (or to --png).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import gymnasium as gym

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit

SOLVE = 475.0


def configs(args: argparse.Namespace) -> tuple[ModelConfig, SearchConfig, TrainConfig]:
    model = ModelConfig(
        num_actions=2,
        backbone="mlp",
        latent_dim=64,
        hidden_sizes=(64,),
        value_support=20,
        reward_support=5,
        discount=0.997,
    )
    search = SearchConfig(
        policy=args.policy, num_simulations=args.simulations, max_num_considered_actions=2
    )
    train = TrainConfig(
        unroll_steps=5,
        td_steps=args.td_steps,
        batch_size=128,
        value_weight=args.value_weight,
        reanalyse_fraction=args.reanalyse,
        learning_rate=3e-3,
        warmup_steps=200,
        decay_steps=args.max_steps,
        end_lr_fraction=0.1,
        num_envs=8,
        replay_ratio=args.ratio,
        warmup_env_steps=500,
        max_env_steps=args.max_steps,
        eval_every=args.eval_every,
        eval_episodes=20,
        solve_score=SOLVE,
        seed=args.seed,
        log_every=500,
        temperature_schedule=((0.0, 1.0), (0.3, 0.5), (0.6, 0.25)),
    )
    return model, search, train


def plot(history: list, train_log: list, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    tr = [r for r in train_log if r.get("train_return") is not None]
    ax.plot(
        [r["env_steps"] for r in tr],
        [r["train_return"] for r in tr],
        alpha=0.6,
        label="training episodes (mean of last 20)",
    )
    ax.plot(
        [r["env_steps"] for r in history],
        [r["eval_mean"] for r in history],
        "o-",
        label="greedy evaluation (20 episodes)",
    )
    ax.axhline(SOLVE, color="grey", ls="--", lw=1, label="solved (475)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run(args: argparse.Namespace) -> dict:
    model_cfg, search_cfg, train_cfg = configs(args)
    model = MuZeroModel(model_cfg, search_cfg)
    train_log: list = []
    t0 = time.perf_counter()

    def on_metrics(record: dict) -> None:
        if "train_return" in record:
            train_log.append(record)
        else:
            print(json.dumps(record), file=sys.stderr, flush=True)

    result = fit(
        model,
        lambda: gym.make("CartPole-v1"),
        train_cfg,
        progress=args.progress,
        on_metrics=on_metrics,
    )
    wall = time.perf_counter() - t0
    out = {
        "task": "CartPole-v1",
        "seed": args.seed,
        "env_steps_to_solve": result.solved_env_steps,
        "solved": result.solved_env_steps is not None,
        "env_steps": result.env_steps,
        "updates": result.updates,
        "best_eval_mean": result.best_score,
        "wall_time_s": round(wall, 1),
        "evaluations": result.history,
        "train_curve": [
            {"env_steps": r["env_steps"], "train_return": r["train_return"]} for r in train_log
        ],
        "config": {
            "model": dataclasses.asdict(model_cfg),
            "search": dataclasses.asdict(search_cfg),
            "train": dataclasses.asdict(train_cfg),
        },
    }
    return out


def summarise(paths: list[Path], out_json: Path, png: Path) -> dict:
    """Median env_steps_to_solve over per-seed JSONs (an unsolved seed counts as infinite)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    runs = [json.loads(p.read_text()) for p in paths]
    steps = [r["env_steps_to_solve"] if r["solved"] else float("inf") for r in runs]
    median = float(np.median(steps))
    out = {
        "task": "CartPole-v1",
        "solve_rule": "greedy evaluation mean of 20 episodes >= 475",
        "command": "nice -n 5 .venv/bin/python benchmarks/cartpole.py --seed S --json ...",
        "median_env_steps_to_solve": median if np.isfinite(median) else None,
        "target_median_env_steps": 30_000,
        "seeds": [
            {
                k: r[k]
                for k in ("seed", "env_steps_to_solve", "best_eval_mean", "wall_time_s", "updates")
            }
            for r in runs
        ],
        "config": runs[0]["config"],
    }
    out_json.write_text(json.dumps(out, indent=2) + "\n")
    fig, ax = plt.subplots(figsize=(6.5, 3.8), dpi=120)
    for r in runs:
        ev = r["evaluations"]
        ax.plot(
            [e["env_steps"] for e in ev],
            [e["eval_mean"] for e in ev],
            "o-",
            ms=3,
            label=f"seed {r['seed']}: solved at {r['env_steps_to_solve']}",
        )
    ax.axhline(SOLVE, color="grey", ls="--", lw=1)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("greedy evaluation return (20 episodes)")
    ax.set_title("lab.agent MuZero on CartPole-v1")
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--png", type=Path, default=None)
    p.add_argument("--policy", default="muzero", choices=["muzero", "gumbel"])
    p.add_argument("--simulations", type=int, default=32)
    p.add_argument("--ratio", type=float, default=1.0, help="updates per environment step")
    p.add_argument("--td-steps", type=int, default=50)
    p.add_argument("--value-weight", type=float, default=0.5)
    p.add_argument(
        "--reanalyse",
        type=float,
        default=0.5,
        help="share of each batch whose bootstrap values use the latest params",
    )
    p.add_argument("--max-steps", type=int, default=40_000)
    p.add_argument("--eval-every", type=int, default=1_000)
    p.add_argument("--progress", action="store_true")
    p.add_argument(
        "--summarise",
        type=Path,
        nargs="+",
        default=None,
        help="per-seed JSONs to combine into --json and --png",
    )
    args = p.parse_args()
    if args.summarise:
        out = summarise(
            args.summarise,
            args.json or Path("benchmarks/cartpole_results.json"),
            args.png or Path("benchmarks/cartpole_curve.png"),
        )
        print(json.dumps({k: out[k] for k in ("median_env_steps_to_solve", "seeds")}))
        return
    out = run(args)
    text = json.dumps(out, indent=2)
    summary = {k: out[k] for k in ("seed", "env_steps_to_solve", "best_eval_mean", "wall_time_s")}
    print(json.dumps(summary))
    if args.json:
        args.json.write_text(text + "\n")
    png = args.png or (args.json.with_suffix(".png") if args.json else None)
    if png:
        plot(
            out["evaluations"], out["train_curve"], png, f"CartPole-v1, lab.agent seed {args.seed}"
        )


if __name__ == "__main__":
    main()
