"""Haiku backbones for representation, prediction and dynamics: MLP, ResNet, EfficientZero-style.

Every network here is a haiku module built once inside the model's transform:
  representation(obs pytree [B, ...]) -> hidden [B, ...]
  prediction(hidden) -> (policy_logits [B, A], value_logits [B, V])
  dynamics(hidden, action [B] int) -> (next_hidden [B, ...], reward_logits [B, R])
The model min-max scales every hidden state to [0, 1]; the modules need not.
"""

from __future__ import annotations

from typing import Any

import haiku as hk
import jax
import jax.numpy as jnp

from lab.agent.types import AgentError, ModelConfig


def min_max_scale(h: jax.Array) -> jax.Array:
    """Scale each sample's hidden state to [0, 1] over all non-batch axes; [B, ...] -> same."""
    axes = tuple(range(1, h.ndim))
    lo = jnp.min(h, axis=axes, keepdims=True)
    hi = jnp.max(h, axis=axes, keepdims=True)
    return (h - lo) / jnp.maximum(hi - lo, 1e-5)


def flatten_obs(obs: Any) -> jax.Array:
    """Concatenate every leaf of an observation pytree into [B, D] float32."""
    leaves = jax.tree_util.tree_leaves(obs)
    flat = [jnp.reshape(x, (x.shape[0], -1)).astype(jnp.float32) for x in leaves]
    return jnp.concatenate(flat, axis=-1)


def _image(obs: Any, key: str | None) -> jax.Array:
    """The image leaf [B, H, W, C] as float32 (uint8 scaled to [0, 1])."""
    if isinstance(obs, dict):
        if key is None:
            if len(obs) != 1:
                raise AgentError("conv backbone needs ModelConfig.image_key for a dict observation")
            key = next(iter(obs))
        obs = obs[key]
    x = jnp.asarray(obs)
    if x.ndim != 4:
        raise AgentError(f"conv backbone expects images [B, H, W, C], got shape {x.shape}")
    return x.astype(jnp.float32) / 255.0 if x.dtype == jnp.uint8 else x.astype(jnp.float32)


# --- MLP -------------------------------------------------------------------------------------


class MLPRepresentation(hk.Module):
    def __init__(self, cfg: ModelConfig, name: str = "representation"):
        super().__init__(name=name)
        self.net = hk.nets.MLP([*cfg.hidden_sizes, cfg.latent_dim], activation=jax.nn.elu)

    def __call__(self, obs: Any) -> jax.Array:
        return self.net(flatten_obs(obs))  # [B, D]


class MLPPrediction(hk.Module):
    def __init__(self, cfg: ModelConfig, name: str = "prediction"):
        super().__init__(name=name)
        self.policy = hk.nets.MLP(
            [*cfg.hidden_sizes, cfg.num_actions], activation=jax.nn.elu, name="policy"
        )
        self.value = hk.nets.MLP(
            [*cfg.hidden_sizes, 2 * cfg.value_support + 1], activation=jax.nn.elu, name="value"
        )

    def __call__(self, h: jax.Array) -> tuple[jax.Array, jax.Array]:
        return self.policy(h), self.value(h)


class MLPDynamics(hk.Module):
    def __init__(self, cfg: ModelConfig, name: str = "dynamics"):
        super().__init__(name=name)
        self.num_actions = cfg.num_actions
        self.next = hk.nets.MLP(
            [*cfg.hidden_sizes, cfg.latent_dim], activation=jax.nn.elu, name="next"
        )
        self.reward = hk.nets.MLP(
            [*cfg.hidden_sizes, 2 * cfg.reward_support + 1], activation=jax.nn.elu, name="reward"
        )

    def __call__(self, h: jax.Array, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = jnp.concatenate([h, jax.nn.one_hot(action, self.num_actions)], axis=-1)
        nxt = self.next(x)
        return nxt, self.reward(nxt)


# --- convolutional ---------------------------------------------------------------------------


class ResBlock(hk.Module):
    """Pre-activation residual block: (LN, relu, conv3x3) x 2 + skip; [B, H, W, C] -> same."""

    def __init__(self, channels: int, name: str | None = None):
        super().__init__(name=name)
        self.channels = channels

    def __call__(self, x: jax.Array) -> jax.Array:
        y = x
        for i in range(2):
            y = hk.LayerNorm(
                axis=(-3, -2, -1), create_scale=True, create_offset=True, name=f"ln{i}"
            )(y)
            y = hk.Conv2D(self.channels, 3, name=f"conv{i}")(jax.nn.relu(y))
        return x + y


def _conv_head(x: jax.Array, head_channels: int, hidden: int, out: int, name: str) -> jax.Array:
    """1x1 conv reduction, flatten, MLP; [B, H, W, C] -> [B, out]."""
    with hk.name_scope(name):
        y = jax.nn.relu(hk.Conv2D(head_channels, 1, name="reduce")(x))
        y = jnp.reshape(y, (y.shape[0], -1))
        return hk.nets.MLP([hidden, out], name="mlp")(y)


class ConvRepresentation(hk.Module):
    def __init__(self, cfg: ModelConfig, name: str = "representation"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, obs: Any) -> jax.Array:
        cfg = self.cfg
        x = _image(obs, cfg.image_key)
        if cfg.backbone == "efficientzero":
            # EfficientZero's Atari stem: two stride-2 stages, each followed by a residual block.
            x = hk.Conv2D(cfg.channels // 2, 3, stride=2, name="stem0")(x)
            x = ResBlock(cfg.channels // 2, name="stem_res0")(jax.nn.relu(x))
            x = hk.Conv2D(cfg.channels, 3, stride=2, name="stem1")(x)
            x = ResBlock(cfg.channels, name="stem_res1")(jax.nn.relu(x))
        else:
            x = jax.nn.relu(hk.Conv2D(cfg.channels, 3, name="stem")(x))
        for i in range(cfg.repr_blocks):
            x = ResBlock(cfg.channels, name=f"res{i}")(x)
        return x  # [B, H', W', C]


class ConvPrediction(hk.Module):
    def __init__(self, cfg: ModelConfig, name: str = "prediction"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, h: jax.Array) -> tuple[jax.Array, jax.Array]:
        cfg = self.cfg
        x = h
        for i in range(cfg.pred_blocks):
            x = ResBlock(cfg.channels, name=f"res{i}")(x)
        policy = _conv_head(x, cfg.head_channels, cfg.head_hidden, cfg.num_actions, "policy")
        value = _conv_head(
            x, cfg.head_channels, cfg.head_hidden, 2 * cfg.value_support + 1, "value"
        )
        return policy, value


class ConvDynamics(hk.Module):
    def __init__(self, cfg: ModelConfig, name: str = "dynamics"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, h: jax.Array, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        cfg = self.cfg
        b, hh, ww, _ = h.shape
        # A learned action embedding broadcast over the plane scales to many actions (NTS: G*G).
        emb = hk.Embed(cfg.num_actions, cfg.action_channels, name="action")(action)
        planes = jnp.broadcast_to(emb[:, None, None, :], (b, hh, ww, cfg.action_channels))
        x = hk.Conv2D(cfg.channels, 3, name="in")(jnp.concatenate([h, planes], axis=-1))
        x = h + jax.nn.relu(x)
        for i in range(cfg.dyn_blocks):
            x = ResBlock(cfg.channels, name=f"res{i}")(x)
        reward = _conv_head(
            x, cfg.head_channels, cfg.head_hidden, 2 * cfg.reward_support + 1, "reward"
        )
        return x, reward


def default_networks(cfg: ModelConfig) -> tuple[hk.Module, hk.Module, hk.Module]:
    """(representation, prediction, dynamics) for cfg.backbone; call inside a transform."""
    if cfg.backbone == "mlp":
        return MLPRepresentation(cfg), MLPPrediction(cfg), MLPDynamics(cfg)
    return ConvRepresentation(cfg), ConvPrediction(cfg), ConvDynamics(cfg)
