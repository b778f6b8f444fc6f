"""Demonstration episodes: frontier-agent rollouts in replay format, for the warm start.

The lab's departure from the paper (which starts from random parameters). The frontier agent
drives the simulator on `train` scenes and every decision is stored as a replay `Episode`
exactly as self-play would store it (the NTS network input, the scaled reward, the legal
goals and the SLAM targets), with
  policies[t] = (1 - smoothing) * onehot(frontier goal) + smoothing * uniform(legal goals),
  values[t]   = the discounted return-to-go of the demonstration (the frontier policy's value),
so the full NTS loss (dynamics, reward, value, policy and the SLAM head along the unroll)
trains on them before self-play, and they stay in the replay afterwards.

  eps = demo_episodes(cfg, "train", episodes=12, seed=0)   # -> list[Episode]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lab.agent.types import Episode
from lab.nts.config import NTSConfig
from lab.nts.envs import SlamTargetsFn, goal_mask, make_env
from lab.nts.preprocess import preprocess


def return_to_go(rewards: np.ndarray, discount: float) -> np.ndarray:
    """[T] rewards -> [T + 1] discounted returns from each step (0 after the last)."""
    out = np.zeros(len(rewards) + 1, np.float32)
    for t in range(len(rewards) - 1, -1, -1):
        out[t] = rewards[t] + discount * out[t + 1]
    return out


def demo_policy(action: int, legal: np.ndarray, smoothing: float) -> np.ndarray:
    """[A] policy target: the demonstrated goal with ``smoothing`` spread over the legal goals
    and the demonstrated one (frontier may pick a goal the mask does not know reachable)."""
    legal = legal | (np.arange(legal.size) == action)
    p = smoothing * legal / legal.sum()
    p[action] += 1.0 - smoothing
    return p.astype(np.float32)


def demo_episodes(cfg: NTSConfig, scenes: Any = "train", episodes: int = 10, seed: int = 0,
                  max_steps: int = 1000, smoothing: float = 0.1) -> list[Episode]:
    """``episodes`` frontier rollouts (env seed ``seed + i``) as replay episodes.

    Each is T decisions long: obs leaves [T+1, S, S, C] uint8, policies [T, A], values
    [T+1], legal [T, A] and extras "map" [T+1, R, R, 2] / "pose" [T+1, 4] / "side" [T+1]
    (the targets self-play stores, `lab.nts.envs.SlamTargetsFn`).
    """
    from lab.baselines import FrontierAgent  # the baselines sit beside the env, not in NTS

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if not 0.0 <= smoothing < 1.0:
        raise ValueError(f"smoothing must be in [0, 1), got {smoothing}")
    env = make_env(cfg, scenes, max_steps)  # cfg's noise and pose estimator too
    targets_fn = SlamTargetsFn(cfg)
    out = []
    try:
        for i in range(episodes):
            agent = FrontierAgent(cfg.goals, seed=seed + i)
            obs, info = env.reset(seed=seed + i)
            agent.reset(obs, info, seed=seed + i)
            net_obs, extras, actions, rewards, policies, legal = [], [], [], [], [], []
            while True:
                net_obs.append(preprocess(obs, info, cfg))
                extras.append(targets_fn(info))
                action = int(agent.act(obs, info).action)
                ok = goal_mask(info).copy()  # (may be the env's own array)
                ok[action] = True  # the demonstrated goal is legal in its own episode
                actions.append(action)
                policies.append(demo_policy(action, ok, smoothing))
                legal.append(ok)
                obs, reward, term, trunc, info = env.step(action)
                rewards.append(float(reward) * cfg.reward_scale)
                if term or trunc:
                    net_obs.append(preprocess(obs, info, cfg))
                    extras.append(targets_fn(info))
                    break
            r = np.asarray(rewards, np.float32)
            out.append(Episode(
                obs=np.stack(net_obs), actions=np.asarray(actions, np.int32), rewards=r,
                policies=np.stack(policies), values=return_to_go(r, cfg.discount),
                legal=np.stack(legal),
                extras={k: np.stack([e[k] for e in extras]) for k in extras[0]},
                terminated=bool(term), truncated=not term))
    finally:
        env.close()
    return out
