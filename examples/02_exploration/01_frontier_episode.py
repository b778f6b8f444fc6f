r"""Run one exploration episode with the frontier agent and save what the robot saw.

Drives `lab/Exploration-v0` on a bundled scene with `FrontierAgent`, prints the coverage
every decision, and writes the last RGB-D frame, the robot's maps and the coverage curve as
PNGs into --out.

    .venv/bin/python examples/02_exploration/01_frontier_episode.py \
        --scene cosy-flat --out runs/explore
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import lab.env  # noqa: F401  (registers lab/Exploration-v0)
from lab.baselines import FrontierAgent


def main(scene: str = "studio", seed: int = 0, out: str = "runs/explore") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = gym.make("lab/Exploration-v0", scenes=scene, goals=10, frame_size=128)
    agent = FrontierAgent(goals=10)
    obs, info = env.reset(seed=seed)
    agent.reset(obs, info, seed=seed)
    while True:
        decision = agent.act(obs, info)
        obs, reward, _, truncated, info = env.step(decision.action)
        print(f"step {info['steps']:4d}  goal {decision.action:3d}  {info['end_reason']:>8s}  "
              f"reward {reward:.3f}  coverage {info['coverage_m2']:6.2f} m^2 "
              f"({info['coverage_ratio']:.3f})")
        if truncated:
            break

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 5, figsize=(16, 3.4))
    axes[0].imshow(obs["rgb"])
    axes[0].set_title("rgb")
    axes[1].imshow(obs["depth"][:, :, 0], cmap="magma")
    axes[1].set_title("depth (m)")
    for ax, k, name in zip(axes[2:], range(3), ("obstacle", "explored", "visited")):
        ax.imshow(obs["map"][k], origin="lower", cmap="gray")
        ax.set_title(f"map: {name}")
    for ax in axes:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(folder / "observation.png")
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(25 * np.arange(1, len(info["curve"]) + 1), info["curve"])
    ax.set_xlabel("low-level steps")
    ax.set_ylabel("coverage (m^2)")
    fig.tight_layout()
    fig.savefig(folder / "coverage.png")
    print(f"wrote {folder / 'observation.png'} and {folder / 'coverage.png'}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="studio")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/explore")
    args = parser.parse_args()
    main(args.scene, args.seed, args.out)
