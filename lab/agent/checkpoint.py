"""Checkpoints: params, optimiser state, config and counters in one pickle-free .npz file.

Layout: arrays "p/<path>" (params, haiku module/name paths), "o/<i>" (optimiser leaves in
order) and "__meta__" (a JSON string: format version, config, counters, the optimiser's
tree structure and every leaf's shape/dtype). Written to a temporary file, then renamed.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import jax
import numpy as np

from lab.agent.types import Checkpoint, CheckpointError

FORMAT_VERSION = 1
_META = "__meta__"


def _param_paths(params: Any) -> dict[str, np.ndarray]:
    out = {}
    for module, leaves in params.items():
        if not isinstance(leaves, dict):
            raise CheckpointError("params must be a haiku dict[module, dict[name, array]]")
        for name, value in leaves.items():
            if "\n" in module or "\n" in name:
                raise CheckpointError(f"unsupported parameter name {module!r}/{name!r}")
            out[f"p/{module}\n{name}"] = np.asarray(value)
    return out


def _structure(tree: Any) -> str:
    return str(jax.tree_util.tree_structure(tree))


def save_checkpoint(
    path: str | os.PathLike, params: Any, opt_state: Any, config: dict, counters: dict
) -> Path:
    """Write atomically; config and counters must be JSON-serialisable."""
    path = Path(path)
    arrays = _param_paths(params)
    opt_leaves = jax.tree_util.tree_leaves(opt_state)
    for i, leaf in enumerate(opt_leaves):
        arrays[f"o/{i}"] = np.asarray(leaf)
    try:
        meta = json.dumps(
            {
                "format_version": FORMAT_VERSION,
                "config": config,
                "counters": counters,
                "opt_structure": _structure(opt_state),
                "num_opt_leaves": len(opt_leaves),
                "shapes": {k: [list(v.shape), v.dtype.str] for k, v in arrays.items()},
            }
        )
    except TypeError as e:
        raise CheckpointError(f"config/counters are not JSON-serialisable: {e}") from e
    arrays[_META] = np.array(meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _read(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt or truncated: {e}") from e
    if _META not in arrays:
        raise CheckpointError(f"checkpoint {path} has no metadata (not a lab.agent checkpoint)")
    try:
        meta = json.loads(str(arrays.pop(_META)))
    except json.JSONDecodeError as e:
        raise CheckpointError(f"checkpoint {path} has unreadable metadata: {e}") from e
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path} has format version {version!r}; "
            f"this lab reads version {FORMAT_VERSION}"
        )
    for k, (shape, dtype) in meta.get("shapes", {}).items():
        a = arrays.get(k)
        if a is None or list(a.shape) != shape or a.dtype.str != dtype:
            raise CheckpointError(f"checkpoint {path} is inconsistent at {k!r}")
    return meta, arrays


def _check_like(path: Path, what: str, got: Any, template: Any) -> Any:
    if _structure(got) != _structure(template):
        raise CheckpointError(f"checkpoint {path}: {what} structure does not match the model")
    for g, t in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(template)):
        if np.shape(g) != np.shape(t):
            raise CheckpointError(
                f"checkpoint {path}: {what} shape {np.shape(g)} does not "
                f"match the model's {np.shape(t)}"
            )
    return got


def load_checkpoint(
    path: str | os.PathLike, params_template: Any = None, opt_state_template: Any = None
) -> Checkpoint:
    """Read a checkpoint; raises CheckpointError, never returns a partial result.

    params come back as a haiku dict. opt_state is rebuilt on `opt_state_template`'s structure
    when given (else a list of leaves). With templates, structures and shapes must match.
    Nothing the caller holds is modified: the caller swaps in the result only on success.
    """
    path = Path(path)
    meta, arrays = _read(path)
    params: dict[str, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        if key.startswith("p/"):
            module, name = key[2:].split("\n", 1)
            params.setdefault(module, {})[name] = value
    n_opt = int(meta.get("num_opt_leaves", 0))
    opt_leaves = [arrays[f"o/{i}"] for i in range(n_opt)]
    if params_template is not None:
        params = _check_like(path, "params", params, jax.device_get(params_template))
        params = jax.tree_util.tree_map(lambda x: x, params)
    opt_state: Any = opt_leaves
    if opt_state_template is not None:
        if meta.get("opt_structure") != _structure(opt_state_template):
            raise CheckpointError(
                f"checkpoint {path}: optimiser state does not match "
                "the optimiser (different optimiser or model)"
            )
        treedef = jax.tree_util.tree_structure(opt_state_template)
        opt_state = jax.tree_util.tree_unflatten(treedef, opt_leaves)
        _check_like(path, "optimiser state", opt_state, opt_state_template)
    return Checkpoint(params, opt_state, meta.get("config", {}), meta.get("counters", {}))
