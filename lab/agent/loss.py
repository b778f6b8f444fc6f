"""The MuZero loss, split into reusable parts so a custom loss adds terms without copying.

un = model.unroll(params, batch)                 # Unrolled, [B, K+1, ...]
terms = muzero_loss_terms(model, un, batch, cfg)  # per-sample [B] terms
loss = weighted_mean(terms.total, batch) + cfg.weight_decay * l2_penalty(params)
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from lab.agent.types import Batch, LossFn, Params, TrainConfig, Unrolled


class LossTerms(NamedTuple):
    """Per-sample [B] cross-entropies (already step-scaled), their weighted sum, and the
    predicted values [B, K+1] (raw scalars) and priorities |v_0 - z_0| [B]."""

    value: Any
    reward: Any
    policy: Any
    total: Any
    value_pred: Any
    priorities: Any


def cross_entropy(target_probs: jax.Array, logits: jax.Array) -> jax.Array:
    """[..., C], [..., C] -> [...]."""
    return -jnp.sum(target_probs * jax.nn.log_softmax(logits, axis=-1), axis=-1)


def step_scale(k1: int) -> jax.Array:
    """[K+1]: 1 for the initial step, 1/K for each unrolled step (MuZero's gradient scale)."""
    k = max(k1 - 1, 1)
    return jnp.concatenate([jnp.ones(1), jnp.full((k1 - 1,), 1.0 / k)])


def muzero_loss_terms(model: Any, un: Unrolled, batch: Batch, cfg: TrainConfig) -> LossTerms:
    mc = model.config
    k1 = un.value_logits.shape[1]
    scale = step_scale(k1)  # [K+1]
    value_t = model.to_support(jnp.asarray(batch.values, jnp.float32), mc.value_support)
    reward_t = model.to_support(jnp.asarray(batch.rewards, jnp.float32), mc.reward_support)
    v = cross_entropy(jax.lax.stop_gradient(value_t), un.value_logits)  # [B, K+1]
    r = cross_entropy(jax.lax.stop_gradient(reward_t), un.reward_logits)  # [B, K]
    logits = jnp.where(batch.legal, un.policy_logits, -1e9)  # invalid actions never predicted
    p = cross_entropy(batch.policies, logits) * batch.step_mask  # [B, K+1]
    v = jnp.sum(v * scale, axis=1)
    r = jnp.sum(r * scale[1:], axis=1)
    p = jnp.sum(p * scale, axis=1)
    total = cfg.value_weight * v + cfg.reward_weight * r + cfg.policy_weight * p
    value_pred = model.to_scalar(un.value_logits, mc.value_support)  # [B, K+1]
    priorities = jnp.abs(value_pred[:, 0] - batch.values[:, 0])
    return LossTerms(
        v, r, p, total, jax.lax.stop_gradient(value_pred), jax.lax.stop_gradient(priorities)
    )


def l2_penalty(params: Params) -> jax.Array:
    """Sum of squares of every weight (biases and norm offsets included, as in muax)."""
    return sum(jnp.sum(jnp.square(x)) for x in jax.tree_util.tree_leaves(params))


def weighted_mean(per_sample: jax.Array, batch: Batch) -> jax.Array:
    """Importance-weighted batch mean of a per-sample [B] loss."""
    return jnp.mean(jnp.asarray(batch.weights, jnp.float32) * per_sample)


def consistency_loss(model: Any, params: Params, un: Unrolled, batch: Batch) -> jax.Array:
    """Per-sample [B] mean squared error over the features between each unrolled hidden state
    g^k(s, a_1..a_k) and the representation of the real observation k steps on
    (stop-gradient: the dynamics moves towards the encoder, EfficientZero's temporal
    consistency). A squared error, not EfficientZero's cosine, because a cosine over the
    min-max-scaled state hardly sees a slowly varying feature such as CartPole's cart
    position. Needs batch.extras["next_obs"] (leaves [B, K, ...]); steps past the episode's
    end count 0."""
    nxt = batch.extras["next_obs"]
    b, k = batch.actions.shape
    flat = jax.tree_util.tree_map(lambda x: jnp.reshape(x, (b * k,) + x.shape[2:]), nxt)
    target = jax.lax.stop_gradient(model.represent(params, flat)).reshape(b, k, -1)
    pred = un.hidden[:, 1:].reshape(b, k, -1)
    err = jnp.mean(jnp.square(pred - target), -1)  # [B, K]
    live = jnp.asarray(batch.state_mask, jnp.float32)[:, 1:]
    return jnp.sum(err * live * step_scale(k + 1)[1:], axis=1)


def muzero_loss(model: Any, params: Params, batch: Batch, cfg: TrainConfig):
    """(loss, aux): aux has scalar metrics and "priorities" [B] for the replay."""
    un = model.unroll(params, batch)
    terms = muzero_loss_terms(model, un, batch, cfg)
    l2 = l2_penalty(params)
    total = terms.total
    if cfg.consistency_weight:
        cons = consistency_loss(model, params, un, batch)
        total = total + cfg.consistency_weight * cons
    loss = weighted_mean(total, batch) + cfg.weight_decay * l2
    aux = {
        "loss": loss,
        "value_loss": jnp.mean(terms.value),
        "reward_loss": jnp.mean(terms.reward),
        "policy_loss": jnp.mean(terms.policy),
        "l2": l2,
        "priorities": terms.priorities,
    }
    if cfg.consistency_weight:
        aux["consistency_loss"] = jnp.mean(cons)
    return loss, aux


def make_muzero_loss(model: Any, cfg: TrainConfig) -> LossFn:
    """The default `loss_fn(params, batch) -> (loss, aux)`."""
    return lambda params, batch: muzero_loss(model, params, batch, cfg)
