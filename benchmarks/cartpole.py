"""CartPole-v1 through `lab.agent.fit`: env steps to a first solve and to "stays solved".

    nice -n 5 .venv/bin/python benchmarks/cartpole.py --seed 0 --max-steps 15000 \
        --json runs/cartpole_seed0.json
    .venv/bin/python benchmarks/cartpole.py --summarise runs/cartpole_seed{0,1,2,3,4}.json \
        --json benchmarks/results/cartpole.json --png docs/images/cartpole_curve.png

A greedy evaluation = the mean return of 20 greedy episodes (fresh seeds, no root noise,
temperature 0), every --eval-every env steps, read from fit's metric records (on_metrics).
`env_steps_to_solve`: the first evaluation averaging >= 475. `env_steps_to_stay_solved`: the
env steps at the fifth of five consecutive evaluations >= 475; the run stops there (through
fit's TrainControl). The settings are `lab.agent`'s defaults; only the action count, the seed,
the budget and the evaluation cadence are given (plus any --set, recorded in the JSON).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import gymnasium as gym

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, TrainControl, fit
from lab.overrides import OverrideError, parse_sets

SOLVE = 475.0
STAY = 5  # consecutive evaluations


def parse_overrides(items: list[str]) -> dict[str, dict]:
    """["train.td_steps=5", ...] -> {"model": {}, "search": {}, "train": {"td_steps": 5}}
    (`lab.overrides`' grammar, the toolkit's three sections)."""
    out: dict[str, dict] = {"model": {}, "search": {}, "train": {}}
    try:
        sets = parse_sets(items)
    except OverrideError as e:
        raise SystemExit(str(e)) from None
    for section, fields in sets.items():
        if section not in out:
            raise SystemExit(f"bad --set {section}.*: the sections are model, search, train")
        out[section].update(fields)
    return out


def configs(args: argparse.Namespace) -> tuple[ModelConfig, SearchConfig, TrainConfig]:
    o = parse_overrides(args.overrides)
    try:
        model = ModelConfig(num_actions=2, **o["model"])
        search = SearchConfig(**o["search"])
        train = TrainConfig(
            **{
                "max_env_steps": args.max_steps,
                "eval_every": args.eval_every,
                "eval_episodes": 20,
                "seed": args.seed,
                **o["train"],
            }
        )
    except TypeError as e:
        raise SystemExit(f"bad --set: {e}") from e
    return model, search, train


class SolveCounter:
    """Reads fit's evaluation records; stops training after STAY consecutive solved ones."""

    def __init__(self, control: TrainControl, stay: int = STAY, solve: float = SOLVE):
        self.control, self.stay, self.solve = control, stay, solve
        self.first: int | None = None
        self.stayed: int | None = None
        self.streak = 0
        self.evaluations: list[dict] = []

    def __call__(self, record: dict) -> None:
        if "eval_mean" not in record:
            return
        self.evaluations.append(record)
        if record["eval_mean"] >= self.solve:
            self.streak += 1
            if self.first is None:
                self.first = record["env_steps"]
            if self.streak >= self.stay and self.stayed is None:
                self.stayed = record["env_steps"]
                self.control.stop()
        else:
            self.streak = 0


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
    control = TrainControl()
    counter = SolveCounter(control)
    train_log: list = []
    t0 = time.perf_counter()

    def on_metrics(record: dict) -> None:
        counter(record)
        if "eval_mean" in record:
            print(json.dumps(record), file=sys.stderr, flush=True)
        elif "train_return" in record:
            train_log.append(record)

    result = fit(
        model,
        lambda: gym.make("CartPole-v1"),
        train_cfg,
        control=control,
        progress=args.progress,
        on_metrics=on_metrics,
    )
    wall = time.perf_counter() - t0
    return {
        "task": "CartPole-v1",
        "seed": args.seed,
        "env_steps_to_solve": counter.first,
        "env_steps_to_stay_solved": counter.stayed,
        "solved": counter.first is not None,
        "stayed_solved": counter.stayed is not None,
        "env_steps": result.env_steps,
        "updates": result.updates,
        "best_eval_mean": result.best_score,
        "wall_time_s": round(wall, 1),
        "evaluations": counter.evaluations,
        "train_curve": [
            {"env_steps": r["env_steps"], "train_return": r["train_return"]} for r in train_log
        ],
        "overrides": parse_overrides(args.overrides),
        "config": {
            "model": dataclasses.asdict(model.config),  # with the bound fit sized
            "search": dataclasses.asdict(search_cfg),
            "train": dataclasses.asdict(train_cfg),
        },
    }


def _median(xs: list) -> float | None:
    """Median with None (never reached) counted as infinite; None if the median is."""
    import numpy as np

    m = float(np.median([float("inf") if x is None else x for x in xs]))
    return m if np.isfinite(m) else None


def summarise(paths: list[Path], out_json: Path, png: Path) -> dict:
    """Medians of env_steps_to_solve and env_steps_to_stay_solved over per-seed JSONs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [json.loads(p.read_text()) for p in paths]
    out = {
        "task": "CartPole-v1",
        "solve_rule": "greedy evaluation mean of 20 episodes >= 475",
        "stay_rule": f"{STAY} consecutive evaluations >= 475 (the fifth's env steps)",
        "command": "nice -n 5 .venv/bin/python benchmarks/cartpole.py --seed S --json ...",
        "median_env_steps_to_solve": _median([r["env_steps_to_solve"] for r in runs]),
        "median_env_steps_to_stay_solved": _median([r["env_steps_to_stay_solved"] for r in runs]),
        "target_median_env_steps_to_stay_solved": 15_000,
        "seeds": [
            {
                k: r[k]
                for k in (
                    "seed",
                    "env_steps_to_solve",
                    "env_steps_to_stay_solved",
                    "best_eval_mean",
                    "wall_time_s",
                    "updates",
                )
            }
            for r in runs
        ],
        "overrides": runs[0]["overrides"],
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
            label=f"seed {r['seed']}: solved {r['env_steps_to_solve']}, "
            f"stays {r['env_steps_to_stay_solved']}",
        )
    ax.axhline(SOLVE, color="grey", ls="--", lw=1)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("greedy evaluation return (20 episodes)")
    ax.set_title("lab.agent MuZero on CartPole-v1 (defaults)")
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
    p.add_argument("--max-steps", type=int, default=30_000)
    p.add_argument("--eval-every", type=int, default=1_000)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="S.F=V")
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
        keys = ("median_env_steps_to_solve", "median_env_steps_to_stay_solved", "seeds")
        print(json.dumps({k: out[k] for k in keys}))
        return
    out = run(args)
    keys = ("seed", "env_steps_to_solve", "env_steps_to_stay_solved", "best_eval_mean")
    print(json.dumps({k: out[k] for k in (*keys, "wall_time_s")}))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    png = args.png or (args.json.with_suffix(".png") if args.json else None)
    if png:
        plot(
            out["evaluations"], out["train_curve"], png, f"CartPole-v1, lab.agent seed {args.seed}"
        )


if __name__ == "__main__":
    main()
