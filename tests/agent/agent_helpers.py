"""Tiny models, episodes and batches for the lab.agent tests (jit compiles are the cost)."""

from __future__ import annotations

import numpy as np
import pytest

from lab.agent import Episode, ModelConfig, MuZeroModel, ReplayBuffer, SearchConfig, TrainConfig


def tiny_config(num_actions: int = 3, **kw) -> ModelConfig:
    base = dict(
        num_actions=num_actions,
        latent_dim=8,
        hidden_sizes=(16,),
        value_support=5,
        reward_support=3,
        discount=0.9,
    )
    base.update(kw)
    return ModelConfig(**base)


def random_episode(
    rng: np.random.Generator,
    length: int,
    num_actions: int,
    obs_dim: int = 4,
    terminated: bool = True,
    extras: bool = False,
) -> Episode:
    p = rng.random((length, num_actions)).astype(np.float32)
    ep = Episode(
        obs=rng.normal(size=(length + 1, obs_dim)).astype(np.float32),
        actions=rng.integers(0, num_actions, size=length).astype(np.int32),
        rewards=rng.normal(size=length).astype(np.float32),
        policies=p / p.sum(-1, keepdims=True),
        values=rng.normal(size=length + 1).astype(np.float32),
        terminated=terminated,
        truncated=not terminated,
    )
    if extras:
        ep.extras = {"pose_target": rng.normal(size=(length + 1, 3)).astype(np.float32)}
    return ep


@pytest.fixture
def tiny_model() -> MuZeroModel:
    return MuZeroModel(tiny_config(), SearchConfig(num_simulations=8))


@pytest.fixture
def tiny_train() -> TrainConfig:
    return TrainConfig(
        unroll_steps=3,
        td_steps=3,
        batch_size=16,
        learning_rate=1e-2,
        warmup_steps=1,
        decay_steps=1000,
    )


def fixed_batch(
    seed: int = 0, batch_size: int = 16, k: int = 3, num_actions: int = 3, extras: bool = False
):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(num_actions, k, 3, 0.9, seed=seed)
    for length in (2, 5, 9, 12):
        buf.add(random_episode(rng, length, num_actions, extras=extras))
    return buf.sample(batch_size)
