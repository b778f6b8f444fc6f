"""The NTS model: `lab.agent.MuZeroModel` with the NTS modules and the SLAM head plugged in."""

from __future__ import annotations

import jax
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig
from lab.nts.config import NTSConfig
from lab.nts.networks import Dynamics, Prediction, Representation, SlamHead

SLAM = "slam"  # name of the extra head: hidden [B, h, h, c] -> (map logits [B, R, R, 2], pose [B, 4])


def model_config(cfg: NTSConfig) -> ModelConfig:
    return ModelConfig(
        num_actions=cfg.num_actions,
        backbone="resnet",  # ignored: every network is NTS's own
        channels=cfg.hidden_channels,
        value_transform="h",  # NTS's supports (and shipped checkpoints) are MuZero's h(x)
        value_support=cfg.value_support,
        reward_support=cfg.reward_support,
        discount=cfg.discount,
    )


def search_config(cfg: NTSConfig) -> SearchConfig:
    return SearchConfig(
        policy=cfg.policy,
        num_simulations=cfg.num_simulations,
        max_num_considered_actions=min(cfg.max_considered, cfg.num_actions),
    )


def train_config(cfg: NTSConfig, total_updates: int = 10_000) -> TrainConfig:
    return TrainConfig(
        unroll_steps=cfg.unroll_steps,
        td_steps=cfg.td_steps,
        batch_size=cfg.batch_size,
        learning_rate=cfg.learning_rate,
        warmup_steps=cfg.warmup_updates,
        decay_steps=max(total_updates, cfg.warmup_updates + 1),
        max_grad_norm=cfg.max_grad_norm,
        weight_decay=cfg.l2,
        value_weight=cfg.value_weight,
        reward_weight=cfg.reward_weight,
        policy_weight=cfg.policy_weight,
        seed=cfg.seed,
    )


def build_model(cfg: NTSConfig) -> MuZeroModel:
    """The MuZero model whose representation/prediction/dynamics are NTS's, plus the SLAM head."""
    return MuZeroModel(
        model_config(cfg),
        search_config(cfg),
        representation=lambda: Representation(cfg),
        prediction=lambda: Prediction(cfg),
        dynamics=lambda: Dynamics(cfg),
        heads={SLAM: lambda: SlamHead(cfg)},
    )


def example_obs(cfg: NTSConfig, batch: int = 1) -> np.ndarray:
    """A zero network input ``[B, S, S, C] uint8`` (for `init`)."""
    return np.zeros((batch, cfg.input_size, cfg.input_size, cfg.input_channels), np.uint8)


def init_params(model: MuZeroModel, cfg: NTSConfig, seed: int = 0):
    """Fresh parameters (jitted: haiku's eager init is slow on CPU)."""
    return jax.jit(model.init)(jax.random.PRNGKey(seed), example_obs(cfg))
