"""Counterfactual rewards: what other goals would have gained, tried in copies of the env.

Self-play and the demonstrations store the reward of the goal taken; the model's reward for
every other goal is an extrapolation, and the search ranks goals by it. This wrapper tries
``trials`` random reachable goals from every state in deep copies of the episode's env (the
episode itself is untouched) and returns their rewards in the info, so the loss can train the
reward of goals not taken (`lab.nts.loss.counterfactual_loss`):

  env = Counterfactuals(make_env(...), trials=2, reward_scale=cfg.reward_scale)
  obs, info = env.reset(seed=0)
  info["counterfactual"]  # {"actions": [M] int32, "rewards": [M] float32, "mask": [M] bool}

Rewards are the env's reward x ``reward_scale`` (the scale the replay stores). A finished
episode's last info has an all-False mask: there is nothing left to try.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np


class Counterfactuals(gym.Wrapper):
    """Adds ``info["counterfactual"]``: ``trials`` random reachable goals' rewards from the
    current state, each from one goal decision in a deep copy of the wrapped env."""

    def __init__(self, env: gym.Env, trials: int, reward_scale: float = 1.0):
        super().__init__(env)
        if trials < 1:
            raise ValueError(f"trials must be >= 1, got {trials}")
        self.trials, self.reward_scale = int(trials), float(reward_scale)
        self._rng = np.random.default_rng(0)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if kwargs.get("seed") is not None:  # the trials' goals follow the episode's seed
            self._rng = np.random.default_rng(int(kwargs["seed"]) + 1)
        return obs, self._tried(info, finished=False)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._tried(info, terminated or truncated)

    def _tried(self, info: dict, finished: bool) -> dict:
        m = self.trials
        actions = np.zeros(m, np.int32)
        rewards = np.zeros(m, np.float32)
        mask = np.zeros(m, bool)
        if not finished:
            legal = np.flatnonzero(np.asarray(info["valid_goals"], bool))
            if legal.size:
                actions[:] = self._rng.choice(legal, m, replace=legal.size < m)
                for j, a in enumerate(actions):
                    trial = copy.deepcopy(self.env)
                    rewards[j] = trial.step(int(a))[1] * self.reward_scale
                mask[:] = True
        info = dict(info)  # not the env's own dict
        info["counterfactual"] = {"actions": actions, "rewards": rewards, "mask": mask}
        return info
