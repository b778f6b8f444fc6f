"""The NTS model: `lab.agent.MuZeroModel` with the NTS modules and the SLAM head plugged in."""

from __future__ import annotations

import functools

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig
from lab.nts.config import NTSConfig
from lab.nts.networks import Dynamics, Prediction, Representation, SlamHead, scale_hidden

# name of the extra head: hidden [B, h, h, c] -> (map logits [B, R, R, 2], pose [B, 4])
SLAM = "slam"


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
        reanalyse_fraction=cfg.reanalyse_fraction,
        seed=cfg.seed,
    )


# A stride-2 3x3 "SAME" transposed conv, out[2m+a, 2n+b] (lax.conv_transpose, kernel not
# flipped, padding (2, 1)), reads x[m-1..m, n-1..n] with these taps of w per phase (a, b):
# a = 0 uses kernel rows 0 (x[m-1]) and 2 (x[m]); a = 1 uses row 1 (x[m]); columns alike.
_PHASE_TAPS = {0: {0: 0, 1: 2}, 1: {1: 1}}  # phase -> {input offset (0: m-1, 1: m): kernel row}


def phase_conv_transpose(x: jax.Array, w: jax.Array) -> jax.Array:
    """Exactly haiku's ``Conv2DTranspose(O, 3, stride=2, padding="SAME")`` without the bias,
    as ONE ordinary 2x2 convolution to 4*O channels (the four output phases) and a
    depth-to-space; XLA's CPU gradient of the dilated convolution behind conv_transpose is
    several times slower than that of an ordinary one.

    x [B, H, W, I], w [3, 3, O, I] (haiku's HWOI) -> [B, 2H, 2W, O].
    """
    b, h, wd, i = x.shape
    o = w.shape[2]
    wt = jnp.transpose(w, (0, 1, 3, 2))  # [3, 3, I, O]
    zero = jnp.zeros((i, o), w.dtype)
    phases = []
    for a in (0, 1):
        for c in (0, 1):
            rows, cols = _PHASE_TAPS[a], _PHASE_TAPS[c]
            phases.append(jnp.stack([jnp.stack([
                wt[rows[dy], cols[dx]] if dy in rows and dx in cols else zero
                for dx in (0, 1)]) for dy in (0, 1)]))  # [2, 2, I, O]
    kernel = jnp.stack(phases, axis=3).reshape(2, 2, i, 4 * o)  # phase-major channels
    xp = jnp.pad(x, ((0, 0), (1, 0), (1, 0), (0, 0)))
    y = jax.lax.conv_general_dilated(xp, kernel, (1, 1), "VALID",
                                     dimension_numbers=("NHWC", "HWIO", "NHWC"))
    y = y.reshape(b, h, wd, 2, 2, o).transpose(0, 1, 3, 2, 4, 5)
    return y.reshape(b, 2 * h, 2 * wd, o)


def _fast_transposed_convs(next_fn, args, kwargs, context):
    """haiku interceptor: Conv2DTranspose(3, stride 2, SAME, NHWC) -> phase_conv_transpose on
    the module's own parameters (same names, same values, same outputs); others unchanged."""
    mod = context.module
    plain = (isinstance(mod, hk.Conv2DTranspose) and context.method_name == "__call__"
             and mod.kernel_shape == (3, 3) and tuple(mod.stride) == (2, 2)
             and mod.padding == "SAME" and mod.output_shape is None and mod.mask is None
             and mod.channel_index == -1 and len(args) == 1 and not kwargs
             and jnp.ndim(args[0]) == 4)
    if not plain:
        return next_fn(*args, **kwargs)
    x = jnp.asarray(args[0])
    cin = x.shape[-1]
    w_init = mod.w_init or hk.initializers.TruncatedNormal(stddev=1.0 / np.sqrt(9 * cin))
    w = hk.get_parameter("w", (3, 3, mod.output_channels, cin), x.dtype, init=w_init)
    out = phase_conv_transpose(x, w)
    if mod.with_bias:
        out = out + hk.get_parameter("b", (mod.output_channels,), x.dtype, init=mod.b_init)
    return out


def _slam_head(cfg: NTSConfig):
    """The SLAM head factory, its transposed convolutions computed by `phase_conv_transpose`."""
    head = SlamHead(cfg)

    def apply(hidden):
        with hk.intercept_methods(_fast_transposed_convs):
            return head(hidden)

    return apply


def build_model(cfg: NTSConfig) -> MuZeroModel:
    """The MuZero model whose representation/prediction/dynamics are NTS's, plus the SLAM head."""
    return MuZeroModel(
        model_config(cfg),
        search_config(cfg),
        representation=lambda: Representation(cfg),
        prediction=lambda: Prediction(cfg),
        dynamics=lambda: Dynamics(cfg),
        heads={SLAM: lambda: _slam_head(cfg)},
        **({"scale_hidden": functools.partial(scale_hidden, channels=cfg.hidden_channels)}
           if cfg.memory_channels else {}),
    )


def example_obs(cfg: NTSConfig, batch: int = 1) -> np.ndarray:
    """A zero network input ``[B, S, S, C] uint8`` (for `init`)."""
    return np.zeros((batch, cfg.input_size, cfg.input_size, cfg.input_channels), np.uint8)


def init_params(model: MuZeroModel, cfg: NTSConfig, seed: int = 0):
    """Fresh parameters (`MuZeroModel.init`, compiled by `lab.jit_init`)."""
    return model.init(jax.random.PRNGKey(seed), example_obs(cfg))
