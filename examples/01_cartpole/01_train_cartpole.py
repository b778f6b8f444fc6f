"""Train MuZero on CartPole-v1 with lab.agent.

Acts in 8 vectorised CartPole envs with a 32-simulation MuZero search, learns from
prioritised 5-step windows with 50-step targets (half of each batch
reanalysed), evaluates greedily every 1,000 steps and stops
once 20 greedy episodes average 475. Checkpoints and metrics.jsonl go to --out.

    .venv/bin/python examples/01_cartpole/01_train_cartpole.py --out runs/cartpole
"""

from __future__ import annotations

import argparse

import gymnasium as gym

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, fit, load_checkpoint


def main(out: str = "runs/cartpole", seed: int = 0, max_steps: int = 40_000) -> None:
    model = MuZeroModel(
        ModelConfig(
            num_actions=2,
            latent_dim=64,
            hidden_sizes=(64,),
            value_support=20,
            reward_support=5,
            discount=0.997,
        ),
        SearchConfig(policy="muzero", num_simulations=32),
    )
    config = TrainConfig(
        unroll_steps=5,
        td_steps=50,
        batch_size=128,
        replay_ratio=1.0,
        value_weight=0.5,
        reanalyse_fraction=0.5,
        warmup_env_steps=500,
        decay_steps=max_steps,
        num_envs=8,
        max_env_steps=max_steps,
        temperature_schedule=((0.0, 1.0), (0.3, 0.5), (0.6, 0.25)),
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
    p.add_argument("--max-steps", type=int, default=40_000)
    a = p.parse_args()
    main(a.out, a.seed, a.max_steps)
