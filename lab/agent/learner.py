"""The learner: an optax optimiser and whole-update jitted steps.

`update(state, batch)` is one gradient step; `update_many(state, batches)` runs U steps over
U pre-sampled batches (leaves [U, B, ...]) in ONE jitted call (an unrolled `lax.scan`): loss,
gradient, clipping, Adam and the priorities of every step stay on the device, and the host sees
one dispatch and one transfer per U updates. Both donate the incoming `TrainState` (its buffers
are reused for the new one), so a caller must not keep the old state; hand copies of the
parameters to anything that outlives an update (`params_copy`).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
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


def params_copy(params: Any) -> Any:
    """A host (numpy) copy of `params` that survives the next (donating) update."""
    return jax.tree_util.tree_map(lambda x: np.array(x, copy=True), params)


class Learner:
    """Owns the optimiser and the loss; knows nothing of environments.

    loss_fn: `loss_fn(params, batch) -> (loss, aux)`, default the MuZero loss. aux holds
    scalar metrics and optionally "priorities" [B] (returned by the updates for the replay).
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
        self.update = jax.jit(self._update, donate_argnums=0)
        self.update_many = jax.jit(self._update_many, donate_argnums=0)

    def init(self, rng: jax.Array, obs: Any) -> TrainState:
        """A fresh TrainState from an example observation pytree with a batch axis."""
        params = self.model.init(rng, obs)
        return self.init_from_params(params)

    def init_from_params(self, params: Any) -> TrainState:
        params = jax.tree_util.tree_map(jnp.array, params)  # own buffers: updates donate them
        return TrainState(params, self.optimizer.init(params), jnp.zeros((), jnp.int32))

    @property
    def compiles(self) -> int:
        """Programs compiled so far by `update` and `update_many` (fixed shapes: 1 each)."""
        return int(self.update._cache_size() + self.update_many._cache_size())

    def _update(self, state: TrainState, batch: Batch) -> tuple[TrainState, dict]:
        """One gradient step. metrics: scalars + "priorities" [B] (if the loss gives them)."""
        (loss, aux), grads = jax.value_and_grad(self.loss_fn, has_aux=True)(state.params, batch)
        updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        metrics = {k: v for k, v in dict(aux).items() if k == "priorities" or jnp.ndim(v) == 0}
        metrics.setdefault("loss", loss)
        metrics["grad_norm"] = optax.tree.norm(grads)
        return TrainState(params, opt_state, state.step + 1), metrics

    def _update_many(self, state: TrainState, batches: Batch) -> tuple[TrainState, dict]:
        """U steps over batches with leaves [U, B, ...]; metrics leaves [U] (priorities [U, B])."""

        def body(s, batch):
            return self._update(s, batch)

        # Unrolled: XLA:CPU runs a rolled scan's convolutions several times slower than the
        # same ops straight-line; unrolling costs U x the compile time.
        return jax.lax.scan(body, state, batches, unroll=True)
