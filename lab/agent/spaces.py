"""Network inputs for observation spaces whose values are categories, not quantities.

A Discrete observation (Taxi's state id, FrozenLake's cell) given to an MLP as one number
makes neighbouring ids look alike and the id's size look meaningful; one-hot codes (what
`gymnasium.spaces.flatten` gives, as Gymnasium's FlattenObservation wrapper does) do not.
`fit` uses `default_obs_fn` when it is given no obs_fn.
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
