"""NTS checkpoints: `lab.agent`'s pickle-free format with the NTS config stored beside.

The file's config is ``{"kind": "nts", "nts": NTSConfig.to_dict()}``; the shipped agents are
``lab/assets/checkpoints/nts{G}.ckpt`` (parameters only, no optimiser state, to stay small).
"""

from __future__ import annotations

import functools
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


def check_config_dict(d: Any, where: str) -> NTSConfig:
    """The NTS config stored as `d`, refused (CheckpointError) unless every setting has its
    field's type (an integer field takes no float such as ``1e9``) and lies in its range
    (`lab.nts.config.RANGES`): checked before any model is built from it."""
    if not isinstance(d, dict):
        raise CheckpointError(f"{where}: the NTS config is not an object")
    try:
        return config_from_dict(d)
    except ConfigError as e:
        raise CheckpointError(f"{where}: {e}") from None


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
    cfg = check_config_dict(meta["nts"], f"checkpoint {path}")
    check_params(ckpt.params, cfg, where=f"checkpoint {path}: parameters")
    return cfg, ckpt.params, ckpt.opt_state, ckpt.counters
