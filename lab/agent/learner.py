"""The learner: an optax optimiser and whole-update jitted steps.

`update(state, batch)` is one gradient step; `update_many(state, batches)` runs U steps over
U pre-sampled batches (leaves [U, B, ...]) in ONE jitted call (an unrolled `lax.scan`): loss,
gradient, clipping, Adam and the priorities of every step stay on the device, and the host sees
one dispatch and one transfer per U updates. Both donate the incoming `TrainState` (its buffers
are reused for the new one), so a caller must not keep the old state; hand copies of the
parameters to anything that outlives an update (`params_copy`). The learning-rate schedule
is an argument of both programs (`schedule_args`), not a constant: learners that differ only
in it (another training budget) compile the same programs and share the persistent cache's.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax

from lab.agent.loss import make_muzero_loss
from lab.agent.types import Batch, LossFn, TrainConfig, TrainState

# The TrainConfig fields that only set the learning-rate schedule (`schedule_args`)
SCHEDULE_FIELDS = ("learning_rate", "warmup_steps", "decay_steps", "end_lr_fraction")


def schedule_args(cfg: TrainConfig) -> dict[str, np.ndarray]:
    """`cfg`'s learning-rate schedule as the arrays the jitted updates take: learners that
    differ only in it (another episode budget) share one compiled program.

    The schedule is optax's ``warmup_cosine_decay_schedule(0, lr, W, D, lr * end_lr_fraction)``
    with W = max(warmup_steps, 1), D = max(decay_steps, warmup_steps + 1). Its Python
    arithmetic is done here in double, as optax does, then rounded to f32; the divisions are
    the reciprocal products XLA folds optax's constants into (t / W -> t * (1 / W),
    pi * t / T -> t * (pi * (1 / T)), 0.5 * (1 - alpha) in one factor), so that
    `learning_rate` gives bit for bit the compiled-in schedule's values."""
    peak = float(cfg.learning_rate)
    warmup = max(cfg.warmup_steps, 1)
    cosine_steps = max(cfg.decay_steps, cfg.warmup_steps + 1) - warmup
    if cosine_steps <= 0:  # optax's cosine_decay_schedule refuses it too
        raise ValueError("the cosine decay needs decay_steps > max(warmup_steps, 1), got "
                         f"{cfg.decay_steps} and {cfg.warmup_steps}")
    alpha = 0.0 if peak == 0.0 else peak * cfg.end_lr_fraction / peak
    f32 = np.float32
    return {
        "peak": f32(peak),
        "warmup": np.int32(warmup),
        "inv_warmup": f32(1) / f32(warmup),
        "cosine_steps": f32(float(cosine_steps)),
        "cosine_scale": f32(np.pi) * (f32(1) / f32(float(cosine_steps))),
        "cosine_factor": f32(0.5) * f32(1 - alpha),
        "alpha": f32(alpha),
    }


def learning_rate(count: jax.Array, s: dict) -> jax.Array:
    """The learning rate at update `count` (int32) of the schedule `s` (`schedule_args`):
    a linear warm-up from 0 to peak over W updates, then a cosine decay to alpha * peak."""
    warm = (1 - jnp.clip(count, 0, s["warmup"]).astype(jnp.float32) * s["inv_warmup"]) \
        * -s["peak"] + s["peak"]
    t = jnp.minimum((count - s["warmup"]).astype(jnp.float32), s["cosine_steps"])
    decayed = ((jnp.cos(t * s["cosine_scale"]) + 1) * s["cosine_factor"] + s["alpha"]) * s["peak"]
    return jnp.where(count < s["warmup"], warm, decayed)


def _scale_by_schedule(default: dict) -> optax.GradientTransformationExtraArgs:
    """optax's ``scale_by_learning_rate(schedule)`` (the same ``ScaleByScheduleState``, so
    checkpoints keep their optimiser structure), its schedule from the update's
    ``schedule=`` argument; without one, from `default` (then compiled in)."""

    def init(params):
        del params
        return optax.ScaleByScheduleState(count=jnp.zeros([], jnp.int32))

    def update(updates, state, params=None, *, schedule=None, **extra_args):
        del params, extra_args
        step_size = -1 * learning_rate(state.count, default if schedule is None else schedule)
        updates = jax.tree_util.tree_map(lambda g: jnp.array(step_size, g.dtype) * g, updates)
        return updates, optax.ScaleByScheduleState(count=optax.safe_increment(state.count))

    return optax.GradientTransformationExtraArgs(init, update)


def make_optimizer(cfg: TrainConfig) -> optax.GradientTransformationExtraArgs:
    """Global-norm clipping, then Adam(W) on a linear warm-up + cosine decay schedule
    (`schedule_args`; an update may pass another as ``schedule=``). Built as optax.adamw is
    (``chain(scale_by_adam, add_decayed_weights, scale_by_learning_rate)``)."""
    return optax.chain(
        optax.clip_by_global_norm(cfg.max_grad_norm),
        optax.chain(
            optax.scale_by_adam(),
            optax.add_decayed_weights(cfg.adamw_decay),
            _scale_by_schedule(schedule_args(cfg)),
        ),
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
        self.optimizer = optax.with_extra_args_support(optimizer or make_optimizer(cfg))
        # the schedule is an argument, not a constant, of the compiled updates
        self.schedule = jax.device_put(schedule_args(cfg))
        self._update_jit = jax.jit(self._update, donate_argnums=0)
        self._update_many_jit = jax.jit(self._update_many, donate_argnums=0)

    def update(self, state: TrainState, batch: Batch) -> tuple[TrainState, dict]:
        """One gradient step (see `_update`); donates `state`."""
        return self._update_jit(state, batch, self.schedule)

    def update_many(self, state: TrainState, batches: Batch) -> tuple[TrainState, dict]:
        """U gradient steps in one call (see `_update_many`); donates `state`."""
        return self._update_many_jit(state, batches, self.schedule)

    def with_schedule(self, cfg: TrainConfig) -> Learner:
        """This learner, its compiled updates included, on `cfg`'s learning-rate schedule;
        `cfg` may differ from `self.config` in `SCHEDULE_FIELDS` only (ValueError)."""
        kept = {f: getattr(self.config, f) for f in SCHEDULE_FIELDS}
        if dataclasses.replace(cfg, **kept) != self.config:
            raise ValueError("with_schedule: the config differs in more than the schedule")
        other = copy.copy(self)
        other.config, other.schedule = cfg, jax.device_put(schedule_args(cfg))
        return other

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
        return int(self._update_jit._cache_size() + self._update_many_jit._cache_size())

    def _update(self, state: TrainState, batch: Batch,
                schedule: dict) -> tuple[TrainState, dict]:
        """One gradient step. metrics: scalars + "priorities" [B] (if the loss gives them)."""
        (loss, aux), grads = jax.value_and_grad(self.loss_fn, has_aux=True)(state.params, batch)
        updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params,
                                                   schedule=schedule)
        params = optax.apply_updates(state.params, updates)
        metrics = {k: v for k, v in dict(aux).items() if k == "priorities" or jnp.ndim(v) == 0}
        metrics.setdefault("loss", loss)
        metrics["grad_norm"] = optax.tree.norm(grads)
        return TrainState(params, opt_state, state.step + 1), metrics

    def _update_many(self, state: TrainState, batches: Batch,
                     schedule: dict) -> tuple[TrainState, dict]:
        """U steps over batches with leaves [U, B, ...]; metrics leaves [U] (priorities [U, B])."""

        def body(s, batch):
            return self._update(s, batch, schedule)

        # Unrolled: XLA:CPU runs a rolled scan's convolutions several times slower than the
        # same ops straight-line; unrolling costs U x the compile time.
        return jax.lax.scan(body, state, batches, unroll=True)
