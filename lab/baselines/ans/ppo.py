"""PPO (Schulman et al. 2017) for the ANS global policy: GAE, the clipped surrogate, a value
loss and an entropy bonus, with rlax and optax; one pure, jitted update per rollout.

A rollout is ``T`` decisions of ``N`` envs. `advantages` turns it into GAE advantages and
returns; `make_update` builds ``update(params, opt_state, batch, key) -> (params, opt_state,
metrics)``, ``epochs`` passes over the ``T*N`` samples in ``minibatches`` shuffled
minibatches each (one jitted step per minibatch).
"""

from __future__ import annotations

import functools
from typing import Any

import haiku as hk
import jax
import jax.numpy as jnp
import optax
import rlax

from lab.baselines.ans import heads
from lab.baselines.ans.config import ANSConfig

BATCH_KEYS = ("maps", "mask", "action", "logp", "advantage", "return")


def advantages(rewards: jnp.ndarray, discounts: jnp.ndarray, values: jnp.ndarray,
               lam: float) -> tuple[jnp.ndarray, jnp.ndarray]:
    """GAE over a rollout of N envs.

    Args:
      rewards: ``[T, N]``, r_t after decision t.
      discounts: ``[T, N]``, gamma_t (0 where decision t ended the episode).
      values: ``[T+1, N]``, v(s_t); the last row bootstraps the rollout's end.
      lam: GAE's lambda.
    Returns:
      (advantages ``[T, N]``, returns ``[T, N]`` = advantages + values[:-1]).
    """
    gae = jax.vmap(rlax.truncated_generalized_advantage_estimation,
                   in_axes=(1, 1, None, 1), out_axes=1)
    adv = gae(rewards, discounts, lam, values)
    return adv, adv + values[:-1]


def ppo_loss(params: Any, net: hk.Transformed, batch: dict, cfg: ANSConfig
             ) -> tuple[jnp.ndarray, dict]:
    """The PPO loss on one minibatch of ``B`` samples.

    batch: ``maps [B, S, S, 8] uint8``, ``mask [B, A] bool``, ``action``: the head's raw
    action (``[B] int32`` cells for grid, ``[B, 2]`` points for gaussian), ``logp [B]`` (the
    acting policy's log-probability of it), ``advantage [B]``, ``return [B]``. -> (clipped
    surrogate + vf_coef x 0.5 (v - return)^2 - ent_coef x entropy, metrics).
    """
    out, value = net.apply(params, None, batch["maps"], batch["mask"])
    logp = heads.log_prob(cfg.head, out, batch["action"])
    ratio = jnp.exp(logp - batch["logp"])
    adv = batch["advantage"]
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    pg = rlax.clipped_surrogate_pg_loss(ratio, adv, cfg.clip)
    v_loss = 0.5 * jnp.mean(jnp.square(value - batch["return"]))
    ent = jnp.mean(heads.entropy(cfg.head, out, batch["mask"]))
    loss = pg + cfg.vf_coef * v_loss - cfg.ent_coef * ent
    metrics = {
        "loss": loss, "policy_loss": pg, "value_loss": v_loss, "entropy": ent,
        "approx_kl": jnp.mean(batch["logp"] - logp),
        "clip_frac": jnp.mean((jnp.abs(ratio - 1.0) > cfg.clip).astype(jnp.float32)),
    }
    return loss, metrics


def make_optimizer(cfg: ANSConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.lr))


def make_update(cfg: ANSConfig, net: hk.Transformed, optimizer: optax.GradientTransformation):
    """``update(params, opt_state, batch, key) -> (params, opt_state, metrics)``.

    batch: every `BATCH_KEYS` entry with a leading ``[T*N]`` axis; key: a JAX key for the
    minibatch shuffles; metrics: each loss term averaged over the epochs' minibatches, plus
    ``grad_norm``. Each minibatch step is one pure jitted function; the epochs loop over it
    in Python, since XLA's CPU backend runs convolution gradients inside a `jax.lax.scan`
    about a hundred times slower than outside one.
    """
    grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)

    @jax.jit
    def step(params, opt_state, mb):
        (_, metrics), grads = grad_fn(params, net, mb, cfg)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        params = optax.apply_updates(params, updates)
        metrics["grad_norm"] = jnp.sqrt(sum(jnp.sum(jnp.square(g))
                                            for g in jax.tree_util.tree_leaves(grads)))
        return params, opt_state, metrics

    @functools.partial(jax.jit, static_argnums=1)
    def order(key, n):
        keys = jax.random.split(key, cfg.epochs)
        return jax.vmap(lambda k: jax.random.permutation(k, n))(keys)  # [E, n]

    def update(params, opt_state, batch, key):
        n = int(batch["action"].shape[0])
        mb = n // cfg.minibatches
        idx = order(key, n).reshape(cfg.epochs * cfg.minibatches, mb)
        history = []
        for rows in idx:
            minibatch = jax.tree_util.tree_map(lambda x, rows=rows: x[rows], batch)
            params, opt_state, metrics = step(params, opt_state, minibatch)
            history.append(metrics)
        mean = jax.tree_util.tree_map(lambda *xs: jnp.mean(jnp.stack(xs)), *history)
        return params, opt_state, mean

    return update


def make_act(cfg: ANSConfig, net: hk.Transformed):
    """The jitted ``act(params, maps [N, S, S, 8], mask [N, A], key, greedy) -> (cell [N]
    int32, raw, logp [N], value [N])``: the goal cells for the env and the head's raw actions
    (`lab.baselines.ans.heads`) drawn from the policy, or its mode when ``greedy``."""

    def act(params, maps, mask, key, greedy):
        out, value = net.apply(params, None, maps, mask)
        raw, cell = heads.sample(cfg.head, out, mask, key, greedy, cfg.goals)
        return cell, raw, heads.log_prob(cfg.head, out, raw), value

    return jax.jit(act)
