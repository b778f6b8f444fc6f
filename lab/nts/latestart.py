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
    steps (whole decisions; k at most the env's budget less one decision) before the episode
    is handed over.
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
        # a decision runs at most local_steps steps, so stopping before k + local_steps leaves
        # the agent at least one step of the budget
        base = self.env.unwrapped
        hi = min(self.max_steps, base.max_steps - base.local_steps - 1)
        if hi < 1:
            return obs, info
        k = int(rng.integers(min(MIN_PREFIX_STEPS, hi), hi + 1))
        self.frontier.reset(obs, info, seed=int(rng.integers(2**31)))
        while info["steps"] < k:
            obs, *_, info = self.env.step(self.frontier.act(obs, info).action)
        self.prefix_steps = int(info["steps"])
        return obs, info
