"""NTS checkpoints: `lab.agent`'s pickle-free format with the NTS config stored beside.

The file's config is ``{"kind": "nts", "nts": NTSConfig.to_dict()}``; the shipped agents are
``static/checkpoints/nts{G}.ckpt`` (parameters only, no optimiser state, to stay small).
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


def check_params(params: Any, cfg: NTSConfig, where: str = "parameters") -> None:
    """Raise CheckpointError unless ``params`` has cfg's model structure and shapes."""
    want = param_shapes(cfg)
    if jax.tree_util.tree_structure(params) != jax.tree_util.tree_structure(want):
        raise CheckpointError(f"{where} do not match the NTS model of config {cfg.name!r} "
                              f"(G={cfg.goals}, inputs={cfg.inputs!r})")
    for got, exp in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(want)):
        if tuple(np.shape(got)) != tuple(exp.shape):
            raise CheckpointError(f"{where}: a parameter has shape {np.shape(got)}, the model "
                                  f"expects {tuple(exp.shape)}")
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
    try:
        cfg = config_from_dict(meta["nts"])
    except (ConfigError, TypeError, ValueError) as e:
        raise CheckpointError(f"checkpoint {path} has a bad NTS config: {e}") from e
    check_params(ckpt.params, cfg, where=f"checkpoint {path}: parameters")
    return cfg, ckpt.params, ckpt.opt_state, ckpt.counters
