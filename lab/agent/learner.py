"""The learner: an optax optimiser and a jitted `update(state, batch) -> (state, metrics)`."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax

from lab.agent.loss import make_muzero_loss
from lab.agent.types import Batch, LossFn, TrainConfig, TrainState


def make_optimizer(cfg: TrainConfig) -> optax.GradientTransformation:
    """Global-norm clipping, then Adam(W) on a linear warm-up + cosine decay schedule."""
    schedule = optax.warmup_cosine_decay_schedule(
        init_value=0.0,
        peak_value=cfg.learning_rate,
        warmup_steps=max(cfg.warmup_steps, 1),
        decay_steps=max(cfg.decay_steps, cfg.warmup_steps + 1),
        end_value=cfg.learning_rate * cfg.end_lr_fraction,
    )
    return optax.chain(
        optax.clip_by_global_norm(cfg.max_grad_norm),
        optax.adamw(schedule, weight_decay=cfg.adamw_decay),
    )


class Learner:
    """Owns the optimiser and the loss; knows nothing of environments.

    loss_fn: `loss_fn(params, batch) -> (loss, aux)`, default the MuZero loss. aux holds
    scalar metrics and optionally "priorities" [B] (returned by `update` for the replay).
    """

    def __init__(
        self,
        model: Any,
        cfg: TrainConfig,
        loss_fn: LossFn | None = None,
        optimizer: optax.GradientTransformation | None = None,
    ):
        self.model = model
        self.config = cfg
        self.loss_fn = loss_fn or make_muzero_loss(model, cfg)
        self.optimizer = optimizer or make_optimizer(cfg)
        self.update = jax.jit(self._update)

    def init(self, rng: jax.Array, obs: Any) -> TrainState:
        """A fresh TrainState from an example observation pytree with a batch axis."""
        params = self.model.init(rng, obs)
        return self.init_from_params(params)

    def init_from_params(self, params: Any) -> TrainState:
        return TrainState(params, self.optimizer.init(params), jnp.zeros((), jnp.int32))

    def _update(self, state: TrainState, batch: Batch) -> tuple[TrainState, dict]:
        """One gradient step. metrics: scalars + "priorities" [B] (if the loss gives them)."""
        (loss, aux), grads = jax.value_and_grad(self.loss_fn, has_aux=True)(state.params, batch)
        updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        metrics = dict(aux)
        metrics.setdefault("loss", loss)
        metrics["grad_norm"] = jnp.sqrt(
            sum(jnp.sum(jnp.square(g)) for g in jax.tree_util.tree_leaves(grads))
        )
        return TrainState(params, opt_state, state.step + 1), metrics
