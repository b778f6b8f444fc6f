"""Train MuZero on CartPole-v1 with lab.agent's defaults.

Only the task's facts are given: two actions, the solve score (475) and a budget. Everything
else is the toolkit's default (docs/toolkit.md): symlog two-hot value and reward supports
that fit any return scale, a search that explores by root noise and temperature, n-step
targets with reanalysis and one update per env step. `benchmarks/classic_control.py` runs the
same defaults on Acrobot-v1 and MountainCar-v0 (what they reach: docs/results.md). fit
evaluates greedily every 1,000 steps and stops once 20 greedy episodes average 475.
Checkpoints and metrics.jsonl go to --out.

    .venv/bin/python examples/01_cartpole/01_train_cartpole.py --out runs/cartpole
"""

from __future__ import annotations

import argparse

import gymnasium as gym

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit, load_checkpoint


def main(out: str = "runs/cartpole", seed: int = 0, max_steps: int = 30_000) -> None:
    model = MuZeroModel(ModelConfig(num_actions=2), SearchConfig())
    config = TrainConfig(
        max_env_steps=max_steps,
        eval_every=1_000,
        eval_episodes=20,
        solve_score=475.0,
        seed=seed,
    )
    result = fit(model, lambda: gym.make("CartPole-v1"), config, out_dir=out)
    print(
        f"best greedy mean {result.best_score:.1f}; solved after "
        f"{result.solved_env_steps} env steps ({result.wall_time:.0f} s)"
    )
    best = load_checkpoint(f"{out}/best.npz")
    print("best checkpoint counters:", best.counters)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="runs/cartpole")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=30_000)
    a = p.parse_args()
    main(a.out, a.seed, a.max_steps)
