"""`lab.agent.fit`'s unchanged defaults on discrete classic-control tasks, several seeds each.

    nice -n 5 .venv/bin/python benchmarks/classic_control.py --seeds 0 1 2 \
        --json benchmarks/results/classic_control.json

Per task and seed, the only settings given are the task's action count, its published solve
threshold (fit stops at the first greedy evaluation that reaches it), the seed and the
50,000-step budget; everything else is `ModelConfig` / `SearchConfig` / `TrainConfig`'s
defaults. Each run reports the env steps to the threshold (None if not reached) and the best
greedy mean (20 episodes, fresh seeds, no root noise), beside a uniform-random policy's mean
over 20 seeded episodes. Evaluations run every --eval-every (5,000) env steps. `--set
section.field=value` overrides a default (for development; the JSON records every override,
and the published results use none). `--tasks` takes any Gymnasium id with a Discrete action
space (e.g. LunarLander-v3, after `pip install box2d pygame`); a task outside the three
above gets its spec's reward_threshold as the threshold (None: the best greedy mean only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit
from lab.agent.episode_cap import episode_cap

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cartpole import parse_overrides  # noqa: E402  (one --set parser for both benchmarks)

# Published solve thresholds (Gymnasium's reward_threshold; None: the task has none).
TASKS: dict[str, float | None] = {
    "CartPole-v1": 475.0,
    "Acrobot-v1": -100.0,
    "MountainCar-v0": -110.0,
}
BUDGET = 50_000
EVAL_EPISODES = 20
EVAL_EVERY = 5_000  # a measurement setting: 20 greedy 500-step Acrobot episodes cost ~10k steps


def threshold(task: str) -> float | None:
    """The task's solve threshold: TASKS', else its Gymnasium spec's reward_threshold."""
    return TASKS[task] if task in TASKS else gym.spec(task).reward_threshold


def check_task(task: str) -> str | None:
    """None if `task` is a registered Gymnasium id with a Discrete action space, else why not."""
    try:
        env = gym.make(task)
    except Exception as e:  # noqa: BLE001 - any failure to build is reported as one line
        return f"{task}: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
    try:
        if not isinstance(env.action_space, gym.spaces.Discrete):
            return f"{task}: action space {env.action_space} is not Discrete"
    finally:
        env.close()
    return None


def random_mean(task: str, episodes: int = EVAL_EPISODES, seed: int = 10**6) -> float:
    """Mean return of a uniform-random policy over `episodes` seeded episodes (cut as `fit`
    cuts them: `lab.agent.episode_cap`)."""
    env = gym.make(task)
    rng = np.random.default_rng(seed)
    cap = episode_cap(env) or float("inf")  # fit's cut where the task has no time limit
    total = 0.0
    try:
        for i in range(episodes):
            env.reset(seed=seed + i)
            done, steps = False, 0
            while not done:
                action = env.action_space.start + rng.integers(env.action_space.n)
                _, r, term, trunc, _ = env.step(int(action))
                total += float(r)
                steps += 1
                done = term or trunc or steps >= cap
    finally:
        env.close()
    return total / episodes


def configs(
    task: str, seed: int, budget: int, overrides: dict[str, dict], eval_every: int = EVAL_EVERY
) -> tuple[ModelConfig, SearchConfig, TrainConfig]:
    """The defaults, given only the action count, threshold, seed, budget and eval cadence."""
    env = gym.make(task)
    num_actions = int(env.action_space.n)
    env.close()
    try:
        model = ModelConfig(num_actions=num_actions, **overrides["model"])
        search = SearchConfig(**overrides["search"])
        train = TrainConfig(
            **{
                "max_env_steps": budget,
                "eval_every": eval_every,
                "eval_episodes": EVAL_EPISODES,
                "solve_score": threshold(task),
                "seed": seed,
                **overrides["train"],
            }
        )
    except TypeError as e:
        raise SystemExit(f"bad --set: {e}") from e
    return model, search, train


def run_one(
    task: str, seed: int, budget: int, overrides: dict[str, dict], eval_every: int = EVAL_EVERY
) -> dict:
    model_cfg, search_cfg, train_cfg = configs(task, seed, budget, overrides, eval_every)
    train_log: list = []
    probe: dict = {}

    def on_metrics(record: dict) -> None:
        if "returns_flat" in record:  # fit's probe: the flat task's consistency
            probe.update(returns_flat=record["returns_flat"],
                         consistency_weight=record["consistency_weight"])
        if "eval_mean" in record:
            print(json.dumps({"task": task, "seed": seed, **record}), file=sys.stderr, flush=True)
        elif "train_return" in record:
            train_log.append(record)
            brief = {k: record.get(k) for k in ("env_steps", "updates", "train_return", "loss")}
            print(json.dumps(brief), file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    model = MuZeroModel(model_cfg, search_cfg)
    result = fit(
        model,
        lambda: gym.make(task),
        train_cfg,
        progress=False,
        on_metrics=on_metrics,
    )
    return {
        "task": task,
        "seed": seed,
        "solve_score": train_cfg.solve_score,
        "env_steps_to_solve": result.solved_env_steps,
        "best_eval_mean": result.best_score,
        "env_steps": result.env_steps,
        "budget": budget,
        "eval_every": eval_every,
        "updates": result.updates,
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "support_bound": model.config.support_bound,  # as fit sized it
        **probe,
        "evaluations": result.history,
        "train_curve": [
            {k: r.get(k) for k in ("env_steps", "train_return", "loss")} for r in train_log
        ],
    }


def from_cartpole_run(r: dict) -> dict:
    """A benchmarks/cartpole.py run (the same defaults, stopped once it stays solved) as a run
    record here: its first evaluation >= 475 is the env steps to the threshold."""
    train = r["config"]["train"]
    return {
        "task": "CartPole-v1",
        "seed": r["seed"],
        "solve_score": TASKS["CartPole-v1"],
        "env_steps_to_solve": r["env_steps_to_solve"],
        "best_eval_mean": r["best_eval_mean"],
        "env_steps": r["env_steps"],
        "budget": train["max_env_steps"],
        "eval_every": train["eval_every"],
        "updates": r["updates"],
        "wall_time_s": r["wall_time_s"],
        "source": "benchmarks/cartpole.py",
        "evaluations": r["evaluations"],
        "train_curve": r["train_curve"],
    }


def summarise(runs: list[dict], budget: int, overrides: dict[str, dict]) -> dict:
    """Per task: random mean, per-seed results, medians of steps-to-solve and best greedy mean."""
    tasks = {}
    for task in dict.fromkeys(r["task"] for r in runs):
        rs = [r for r in runs if r["task"] == task]
        steps = [r["env_steps_to_solve"] for r in rs]
        inf_steps = [s if s is not None else float("inf") for s in steps]
        med = statistics.median(inf_steps)
        rand = random_mean(task)
        best = [r["best_eval_mean"] for r in rs]
        tasks[task] = {
            "solve_score": rs[0]["solve_score"],
            "budget_env_steps": max(r.get("budget", budget) for r in rs),
            "eval_every": rs[0].get("eval_every"),
            "random_mean": rand,
            "median_env_steps_to_solve": med if np.isfinite(med) else None,
            "seeds_solved": sum(s is not None for s in steps),
            "median_best_eval_mean": statistics.median(best),
            "beats_random_every_seed": all(b > rand for b in best),
            "seeds": [
                {
                    k: r[k]
                    for k in (
                        "seed",
                        "env_steps_to_solve",
                        "best_eval_mean",
                        "env_steps",
                        "updates",
                        "wall_time_s",
                    )
                }
                for r in rs
            ],
        }
    model, search, train = configs(next(iter(tasks)), 0, budget, overrides)
    return {
        "budget_env_steps": budget,
        "eval_episodes": EVAL_EPISODES,
        "overrides": overrides,
        "tasks": tasks,
        "defaults": {
            "model": {k: v for k, v in dataclasses.asdict(model).items() if k != "num_actions"},
            "search": dataclasses.asdict(search),
            "train": dataclasses.asdict(train),
        },
        "runs": runs,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=list(TASKS),
                   help="Gymnasium ids with a Discrete action space (default: the three above)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--budget", type=int, default=BUDGET, help="env steps per run")
    p.add_argument("--eval-every", type=int, default=EVAL_EVERY, help="env steps between evals")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="S.F=V")
    p.add_argument("--json", type=Path, default=None, help="summary JSON (rewritten per run)")
    p.add_argument(
        "--cartpole-runs",
        type=Path,
        nargs="+",
        default=[],
        help="benchmarks/cartpole.py per-seed JSONs to use as the CartPole-v1 runs in --merge",
    )
    p.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=None,
        help="summary JSONs whose runs to combine into --json (no training)",
    )
    args = p.parse_args()
    bad = [why for why in map(check_task, args.tasks) if why]
    if bad:
        raise SystemExit("cannot run: " + "; ".join(bad))
    overrides = parse_overrides(args.overrides)
    if args.merge:
        runs = [r for path in args.merge for r in json.loads(path.read_text())["runs"]]
        runs += [from_cartpole_run(json.loads(path.read_text())) for path in args.cartpole_runs]
        out = summarise(runs, args.budget, overrides)
        if args.json:
            args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(
            json.dumps(
                {t: {k: v for k, v in s.items() if k != "seeds"} for t, s in out["tasks"].items()}
            )
        )
        return
    runs: list[dict] = []
    for task in args.tasks:
        for seed in args.seeds:
            runs.append(run_one(task, seed, args.budget, overrides, args.eval_every))
            r = runs[-1]
            print(
                json.dumps(
                    {
                        k: r[k]
                        for k in (
                            "task",
                            "seed",
                            "env_steps_to_solve",
                            "best_eval_mean",
                            "wall_time_s",
                        )
                    }
                ),
                flush=True,
            )
            if args.json:  # rewritten after every run, so a cut-off run keeps what finished
                out = summarise(runs, args.budget, overrides)
                args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
