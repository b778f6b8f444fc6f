"""What NTS training acts in: the env, its network input, its SLAM targets and its goal mask.

Self-play (`lab.nts.trainer`) and the frontier demonstrations (`lab.nts.demos`) share them:
  make_env(cfg, scenes, max_steps) -> ExplorationEnv (cfg's goals, frame size, noise and
      pose estimator),
  NTSInputs(env, cfg): obs -> `preprocess(obs, info)` ``[S, S, C] uint8``, reward x
      ``cfg.reward_scale``,
  SlamTargetsFn(cfg): targets_fn(info) -> {"map", "pose", "side"} (`lab.nts.targets`),
  goal_mask(info) -> the reachable goal cells.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numpy as np

from lab.nts.config import NTSConfig
from lab.nts.preprocess import preprocess
from lab.nts.targets import SlamTargets


def make_env(cfg: NTSConfig, scenes: Any, max_steps: int) -> Any:
    """The ExplorationEnv that training acts in: cfg's goals, frame size, noise and pose
    estimator (self-play and demonstrations alike)."""
    from lab.env import ExplorationEnv  # the env is heavy; only training needs it

    return ExplorationEnv(scenes, goals=cfg.goals, frame_size=cfg.frame_size,
                          max_steps=max_steps, noise=cfg.noise,
                          pose_estimator=env_pose_estimator(cfg.pose_estimator))


def env_pose_estimator(kind: str) -> Any:
    """`NTSConfig.pose_estimator` -> the env's ``pose_estimator``: "none" -> False, "scan" ->
    True, "learned" -> the shipped pose net's estimator factory (read once per process)."""
    if kind == "learned":
        return _shipped_learned_estimator()
    return kind == "scan"


@functools.lru_cache(maxsize=1)
def _shipped_learned_estimator() -> Any:
    from lab.nts.pose_net import learned_estimator

    return learned_estimator()


class NTSInputs(gym.Wrapper):
    """The NTS observation function as an env wrapper: obs -> `preprocess(obs, info)`
    ``[S, S, C] uint8``, reward -> reward x ``cfg.reward_scale``; infos pass through."""

    def __init__(self, env: gym.Env, cfg: NTSConfig):
        super().__init__(env)
        self.cfg = cfg
        s, c = cfg.input_size, cfg.input_channels
        self.observation_space = gym.spaces.Box(0, 255, (s, s, c), np.uint8)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return preprocess(obs, info, self.cfg), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return (preprocess(obs, info, self.cfg), float(reward) * self.cfg.reward_scale,
                terminated, truncated, info)


class SlamTargetsFn:
    """targets_fn(info) -> {"map": [R, R, 2] uint8, "pose": [4], "side": [] float32}; one
    frame-index cache per scene (N envs on different scenes do not evict each other)."""

    def __init__(self, cfg: NTSConfig):
        self.size = cfg.map_size
        self._by_scene: dict[Any, SlamTargets] = {}

    def __call__(self, info: dict) -> dict:
        key = (info.get("scene_name"), tuple(info["map_frame"]))
        targets = self._by_scene.get(key)
        if targets is None:
            if len(self._by_scene) > 64:
                self._by_scene.clear()
            targets = self._by_scene[key] = SlamTargets(self.size)
        m, pose = targets(info, info["grid_origin"], info["resolution"])
        return {"map": m, "pose": pose, "side": np.float32(info["map_frame"][2])}


def goal_mask(info: dict) -> np.ndarray:
    """mask_fn(info): the reachable goal cells, or all of them when none is known reachable."""
    legal = np.asarray(info["valid_goals"], bool)
    return legal if legal.any() else np.ones_like(legal)
