"""NTS checkpoints: `lab.agent`'s pickle-free format with the NTS config stored beside.

The file's config is ``{"kind": "nts", "nts": NTSConfig.to_dict()}``; the shipped agents are
``static/checkpoints/nts{G}.ckpt`` (parameters only, no optimiser state, to stay small).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any

import jax
import numpy as np

from lab.agent import CheckpointError, load_checkpoint, save_checkpoint
from lab.nts.config import ConfigError, NTSConfig, config_from_dict
from lab.nts.model import build_model, example_obs
from lab.paths import CHECKPOINTS_DIR


def shipped_checkpoint(goals: int) -> Path:
    return CHECKPOINTS_DIR / f"nts{int(goals)}.ckpt"


@functools.lru_cache(maxsize=8)
def param_shapes(cfg: NTSConfig) -> Any:
    """The parameter tree of cfg's model as ShapeDtypeStructs (no compute)."""
    model = build_model(cfg)
    return jax.eval_shape(model.init, jax.random.PRNGKey(0), example_obs(cfg))


# Ranges of the numeric NTS settings a checkpoint may carry: wide enough for every preset and
# sweep, narrow enough that acting and training on the loaded config fit in memory (a stored
# ``num_simulations: 1e9`` would otherwise be accepted and exhaust it at the next step).
CONFIG_RANGES: dict[str, tuple[float, float]] = {
    "goals": (2, 16), "frame_size": (16, 512), "input_size": (8, 256), "hidden_size": (1, 64),
    "hidden_channels": (1, 512), "repr_blocks": (0, 32), "dynamics_blocks": (0, 32),
    "head_channels": (1, 256), "map_size": (8, 512), "value_support": (1, 1000),
    "reward_support": (1, 1000), "num_simulations": (1, 1000), "max_considered": (1, 1000),
    "unroll_steps": (1, 50), "td_steps": (1, 1000),
    "discount": (0.0, 1.0), "value_weight": (0.0, 1e6), "reward_weight": (0.0, 1e6),
    "policy_weight": (0.0, 1e6), "map_weight": (0.0, 1e6), "pose_weight": (0.0, 1e6),
    "obstacle_pos_weight": (0.0, 1e6), "l2": (0.0, 1.0),
    "trajectories": (1, 1024), "samples_per_trajectory": (1, 1024), "learning_rate": (0.0, 10.0),
    "warmup_updates": (0, 10_000_000), "max_grad_norm": (0.0, 1e6), "replay_ratio": (0.0, 1000.0),
    "warmup_decisions": (0, 10_000_000), "reward_scale": (0.0, 1e6), "episodes": (1, 1000),
    "max_minutes": (0.0, 1e5), "seed": (0, 2**32 - 1),
}
CHANNEL_RANGE, MAX_STAGES = (1, 512), 6


def check_config_dict(d: Any, where: str) -> dict:
    """The stored NTS config `d`, refused (CheckpointError) unless every setting has its
    field's type (an integer field takes no float such as ``1e9``) and lies in CONFIG_RANGES."""
    if not isinstance(d, dict):
        raise CheckpointError(f"{where}: the NTS config is not an object")
    defaults = {f.name: f.default for f in dataclasses.fields(NTSConfig)}
    for key, value in d.items():
        if key not in defaults:
            continue
        default = defaults[key]
        if isinstance(default, tuple):
            ok = (isinstance(value, list) and 1 <= len(value) <= MAX_STAGES
                  and all(type(c) is int and CHANNEL_RANGE[0] <= c <= CHANNEL_RANGE[1]
                          for c in value))
            if not ok:
                raise CheckpointError(f"{where}: NTS setting {key} must be 1-{MAX_STAGES} channel "
                                      f"widths in {list(CHANNEL_RANGE)}")
            continue
        if isinstance(default, str):
            if not isinstance(value, str) or len(value) > 64:
                raise CheckpointError(f"{where}: NTS setting {key} must be a short string")
            continue
        if isinstance(default, bool):
            ok = type(value) is bool
        elif isinstance(default, int):
            ok = type(value) is int
        else:
            ok = type(value) in (int, float) and math.isfinite(value)
        if not ok:
            raise CheckpointError(
                f"{where}: NTS setting {key} must be "
                f"{'an integer' if isinstance(default, int) else 'a finite number'}, "
                f"got {str(value)[:40]}"
            )
        lo, hi = CONFIG_RANGES.get(key, (-math.inf, math.inf))
        if not lo <= value <= hi:
            raise CheckpointError(f"{where}: NTS setting {key} = {str(value)[:40]} "
                                  f"is outside [{lo:g}, {hi:g}]")
    return d


def check_params(params: Any, cfg: NTSConfig, where: str = "parameters") -> None:
    """Raise CheckpointError unless ``params`` has cfg's model structure, shapes and dtypes
    (float16, int64 or complex64 parameters would fail deep inside XLA) and is finite."""
    want = param_shapes(cfg)
    if jax.tree_util.tree_structure(params) != jax.tree_util.tree_structure(want):
        raise CheckpointError(f"{where} do not match the NTS model of config {cfg.name!r} "
                              f"(G={cfg.goals}); was it made by another version of the lab?")
    for got, exp in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(want)):
        if tuple(np.shape(got)) != tuple(exp.shape):
            raise CheckpointError(f"{where}: a parameter has shape {np.shape(got)}, the model "
                                  f"expects {tuple(exp.shape)}")
        dtype = np.dtype(got.dtype) if hasattr(got, "dtype") else np.result_type(got)
        if dtype != np.dtype(exp.dtype):
            raise CheckpointError(f"{where}: a parameter has dtype {dtype}, the model expects "
                                  f"{np.dtype(exp.dtype)}")
        if not np.all(np.isfinite(np.asarray(got))):
            raise CheckpointError(f"{where} hold NaN or infinite values")


def save_nts(path: str | Path, params: Any, cfg: NTSConfig, opt_state: Any = (),
             counters: dict | None = None) -> Path:
    """Atomic write of params (+ optional optimiser state) and the NTS config."""
    params = jax.device_get(params)
    return save_checkpoint(path, params, jax.device_get(opt_state),
                           {"kind": "nts", "nts": cfg.to_dict()}, dict(counters or {}))


def load_nts(path: str | Path, opt_state_template: Any = None):
    """-> (cfg, params, opt_state, counters); CheckpointError on any problem."""
    path = Path(path)
    ckpt = load_checkpoint(path, opt_state_template=opt_state_template)
    meta = ckpt.config if isinstance(ckpt.config, dict) else {}
    if meta.get("kind") != "nts" or not isinstance(meta.get("nts"), dict):
        raise CheckpointError(f"checkpoint {path} is not an NTS checkpoint (no NTS config)")
    for leaf in jax.tree_util.tree_leaves(ckpt.params):  # before any model is built from the file
        if np.dtype(leaf.dtype) != np.float32:
            raise CheckpointError(f"checkpoint {path}: parameters have dtype {leaf.dtype}; "
                                  f"NTS models are float32")
    check_config_dict(meta["nts"], f"checkpoint {path}")
    try:
        cfg = config_from_dict(meta["nts"])
    except (ConfigError, TypeError, ValueError, OverflowError) as e:
        raise CheckpointError(f"checkpoint {path} has a bad NTS config: {e}") from e
    check_params(ckpt.params, cfg, where=f"checkpoint {path}: parameters")
    return cfg, ckpt.params, ckpt.opt_state, ckpt.counters
