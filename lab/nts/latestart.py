"""Self-play episodes that start late in an exploration: the endgame gets more samples.

Where NTS-10 loses to frontier it is in the last few percent of an episode (regions its prior
stops choosing once most of the map is seen), a phase that a 1000-step episode reaches once and
that the replay holds little of. ``LateStart`` lets a frontier agent drive the first part of
some episodes, unrecorded, and hands the agent the rest: the env's step budget counts the
frontier's steps too, so the agent's part is an ordinary episode tail.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

MIN_PREFIX_STEPS = 100


class LateStart(gym.Wrapper):
    """On reset, with probability `fraction`, frontier drives for k ~ U[100, `max_steps`] env
    steps (whole decisions; k below the env's own budget) before the episode is handed over.
    Deterministic given the reset seed.

    Args:
      env: a goal-mode `lab.env.ExplorationEnv` (raw observations and infos).
      fraction: share of episodes that start late, in [0, 1].
      max_steps: the longest prefix, in env steps (>= 100).
    """

    def __init__(self, env: gym.Env, fraction: float, max_steps: int):
        super().__init__(env)
        from lab.baselines import FrontierAgent  # the baselines sit beside the env, not in NTS

        self.fraction = float(fraction)
        self.max_steps = int(max_steps)
        self.frontier = FrontierAgent(goals=env.unwrapped.goals)
        self._rng = np.random.default_rng(0)
        self.prefix_steps = 0  # the last episode's frontier steps

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        rng = np.random.default_rng((int(seed), 7919)) if seed is not None else self._rng
        self.prefix_steps = 0
        if self.fraction <= 0.0 or rng.random() >= self.fraction:
            return obs, info
        hi = min(self.max_steps, self.env.unwrapped.max_steps - 1)  # leave the agent a part
        k = int(rng.integers(min(MIN_PREFIX_STEPS, hi), hi + 1))
        self.frontier.reset(obs, info, seed=int(rng.integers(2**31)))
        while info["steps"] < k:
            obs, _, terminated, truncated, info = self.env.step(self.frontier.act(obs, info).action)
            if terminated or truncated:  # a prefix never uses the whole budget: start over
                obs, info = self.env.reset(seed=seed, options=options)
                return obs, info
        self.prefix_steps = int(info["steps"])
        return obs, info
