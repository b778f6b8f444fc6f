"""Gymnasium spaces as the network and the search see them.

A Discrete observation (Taxi's state id, FrozenLake's cell) given to an MLP as one number
makes neighbouring ids look alike and the id's size look meaningful; one-hot codes (what
`gymnasium.spaces.flatten` gives, as Gymnasium's FlattenObservation wrapper does) do not.
`fit` uses `default_obs_fn` when it is given no obs_fn.

The search's actions are indices 0..A-1; a Discrete(A, start=s) action space takes s..s+A-1,
so `fit` and `evaluate` open such envs through `zero_based` (index i is the env's s + i).
"""

from __future__ import annotations

import functools
from typing import Callable

import gymnasium as gym
import numpy as np

CATEGORICAL = (gym.spaces.Discrete, gym.spaces.MultiDiscrete, gym.spaces.MultiBinary)


def is_categorical(space: gym.Space) -> bool:
    """A categorical space, or a Tuple of categorical and Box spaces with one categorical at
    least (Blackjack's (sum, card, usable ace))."""
    if isinstance(space, CATEGORICAL):
        return True
    if isinstance(space, gym.spaces.Tuple):
        parts = space.spaces
        return all(isinstance(s, (*CATEGORICAL, gym.spaces.Box)) for s in parts) and any(
            isinstance(s, CATEGORICAL) for s in parts
        )
    return False


def one_hot(space: gym.Space, obs) -> np.ndarray:
    """[D] float32: obs flattened by `gymnasium.spaces.flatten` (one-hot for each Discrete)."""
    return np.asarray(gym.spaces.flatten(space, obs), np.float32)


def default_obs_fn(space: gym.Space) -> Callable | None:
    """one_hot for a categorical space (picklable, for Ray actors), else None (obs as given)."""
    return functools.partial(one_hot, space) if is_categorical(space) else None


class ZeroBasedActions(gym.ActionWrapper):
    """A Discrete(n, start=s) env seen as Discrete(n): the agent's index i steps the env with
    s + i."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._start = int(env.action_space.start)
        self.action_space = gym.spaces.Discrete(int(env.action_space.n))

    def action(self, action):
        return self._start + int(action)


def _zero_based_env(env_fn: Callable[[], gym.Env]) -> gym.Env:
    env = env_fn()
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete) and int(space.start) != 0:
        return ZeroBasedActions(env)
    return env


def zero_based(env_fn: Callable[[], gym.Env]) -> Callable[[], gym.Env]:
    """env_fn whose envs take action indices from 0 (picklable, for Ray actors)."""
    if isinstance(env_fn, functools.partial) and env_fn.func is _zero_based_env:
        return env_fn
    return functools.partial(_zero_based_env, env_fn)
