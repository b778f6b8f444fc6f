"""What a short uniform-random rollout tells `fit` about a task before it trains.

Two of fit's defaults adapt to the task from it: the auto value/reward support bound (the
largest |reward|) and, where the returns are flat, the consistency loss
(`lab.agent.flat_tasks`). A task is *flat* when every reward of the rollout is the same and
every episode it finished returned the same: Acrobot and MountainCar (-1 a step until a goal
that random play does not reach, so every episode ends at the time limit's return), not
CartPole (+1 a step, but random episodes end at different lengths).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import gymnasium as gym
import numpy as np

from lab.agent.episode_cap import episode_cap

PROBE_STEPS = 1_000


class RandomProbe(NamedTuple):
    scale: float  # the largest |reward|, or 1 if every reward is 0
    returns: tuple[float, ...]  # the finished episodes' undiscounted returns
    constant_reward: bool  # every reward of the rollout equal

    @property
    def flat(self) -> bool:
        """Every reward and every finished episode's return the same (vacuous for returns
        when no episode finished)."""
        return bool(self.constant_reward and (len(self.returns) < 2 or np.ptp(self.returns) == 0.0))


def random_probe(env_fn: Callable[[], gym.Env], steps: int = PROBE_STEPS, seed: int = 0,
                 mask_fn: Callable | None = None,
                 max_episode_steps: int | None = None) -> RandomProbe:
    """`steps` uniform-random (valid, by mask_fn(info)) actions in one `env_fn()` env, its
    episodes cut as fit's are (`lab.agent.episode_cap`; an endless one would return nothing)."""
    env = env_fn()
    rng = np.random.default_rng(seed)
    rewards: list[float] = []
    returns: list[float] = []
    ret, t = 0.0, 0
    try:
        cap = episode_cap(env, max_episode_steps)
        n = int(env.action_space.n)
        _, info = env.reset(seed=seed)
        for _ in range(steps):
            valid = np.flatnonzero(mask_fn(info)) if mask_fn is not None else np.array([])
            action = int(rng.choice(valid)) if len(valid) else int(rng.integers(n))
            _, r, term, trunc, info = env.step(action)
            rewards.append(float(r))
            ret, t = ret + float(r), t + 1
            if term or trunc or (cap is not None and t >= cap):
                returns.append(ret)
                ret, t = 0.0, 0
                _, info = env.reset()
    finally:
        env.close()
    largest = max((abs(r) for r in rewards), default=0.0)
    return RandomProbe(largest if largest > 0.0 else 1.0, tuple(returns),
                       len(set(rewards)) <= 1)
