"""The robot's own (sensor) map scored as if it were the SLAM head's prediction: the figure the
map memory starts from. Frontier rollouts on `val`, every --every-th decision, the sensor
obstacle plane > threshold (inside the true explored area) and the explored plane > 0.5
against the SLAM targets (`lab.nts.slam_metrics`).

    .venv/bin/python benchmarks/sensor_map_iou.py --episodes 3 [--noise]
"""

from __future__ import annotations

import argparse

import numpy as np

from lab.baselines import FrontierAgent
from lab.env import ExplorationEnv
from lab.nts.config import NTSConfig
from lab.nts.preprocess import preprocess
from lab.nts.slam_metrics import explored_iou, obstacle_iou
from lab.nts.trainer import SlamTargetsFn

THRESHOLDS = (0, 10, 40, 80, 128)  # on the uint8 obstacle fraction


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--every", type=int, default=5)
    p.add_argument("--noise", action="store_true")
    args = p.parse_args()
    cfg = NTSConfig()
    env = ExplorationEnv("val", goals=cfg.goals, frame_size=cfg.frame_size, max_steps=1000,
                         noise=args.noise)
    targets = SlamTargetsFn(cfg)
    obstacle = {t: [] for t in THRESHOLDS}
    explored = []
    for ep in range(args.episodes):
        agent = FrontierAgent(cfg.goals, seed=ep)
        obs, info = env.reset(seed=ep)
        agent.reset(obs, info, seed=ep)
        for n in range(10_000):
            if n % args.every == 0:
                x = preprocess(obs, info, cfg)
                t = targets(info)["map"] / 255.0
                for th in THRESHOLDS:
                    obstacle[th].append(obstacle_iou(x[..., 3] / 255.0, t[..., 0], t[..., 1],
                                                     threshold=th / 255.0))
                explored.append(explored_iou(x[..., 4] / 255.0, t[..., 1]))
            obs, _, term, trunc, info = env.step(int(agent.act(obs, info).action))
            if term or trunc:
                break
    env.close()
    for th in THRESHOLDS:
        print(f"obstacle plane > {th}/255: obstacle IoU {np.mean(obstacle[th]):.3f}")
    print(f"explored plane > 0.5: explored IoU {np.mean(explored):.3f}")


if __name__ == "__main__":
    main()
