"""Checkpoints: params, optimiser state, config and counters in one pickle-free .npz file.

Layout: arrays "p/<path>" (params, haiku module/name paths), "o/<i>" (optimiser leaves in
order) and "__meta__" (a JSON string: format version, config, counters, the optimiser's
tree structure and every leaf's shape/dtype). Written to a temporary file, then renamed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np

from lab import limits, safezip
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
    return safezip.write_npz(path, arrays)


def _parse_meta(path: Path, raw: np.ndarray) -> dict:
    if raw.ndim != 0 or raw.dtype.kind != "U":
        raise CheckpointError(f"checkpoint {path} has malformed metadata")
    text = str(raw)
    if len(text) > limits.MAX_META_BYTES:
        raise CheckpointError(f"checkpoint {path} has {len(text):,} characters of metadata")
    depth = 0
    for ch in text:  # bound nesting before json recurses (brackets in strings count too)
        depth += (ch in "[{") - (ch in "]}")
        if depth > limits.MAX_JSON_DEPTH:
            raise CheckpointError(
                f"checkpoint {path} has metadata nested deeper than {limits.MAX_JSON_DEPTH}"
            )
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as e:  # also a 5000-digit integer
        raise CheckpointError(f"checkpoint {path} has unreadable metadata: {str(e)[:80]}") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"checkpoint {path} has metadata that is not an object")
    return meta


def _is_entry(key: str) -> bool:
    return (
        key == _META
        or (key.startswith("p/") and "\n" in key)
        or (key.startswith("o/") and key[2:].isdigit())
    )


def _read(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """Metadata and arrays; each array's size, dtype and shape is checked from its header
    (and against the metadata) before anything is allocated for it."""
    try:
        found = path.is_file()
    except (OSError, ValueError):
        found = False
    if not found:
        raise CheckpointError(f"checkpoint not found: {str(path)[:200]}")
    try:
        fp = open(path, "rb")
    except OSError as e:
        raise CheckpointError(
            f"checkpoint {path} is unreadable: {e.strerror or type(e).__name__}"
        ) from None
    with fp:
        arrays = safezip.read_npz(
            fp, f"checkpoint {path}", CheckpointError, max_entries=limits.MAX_CHECKPOINT_ENTRIES,
            max_member=limits.MAX_NPZ_MEMBER_BYTES, max_total=limits.MAX_CHECKPOINT_BYTES,
            allowed=_is_entry)
    if _META not in arrays:
        raise CheckpointError(f"checkpoint {path} has no metadata (not a lab.agent checkpoint)")
    meta = _parse_meta(path, arrays.pop(_META))
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path} has format version {str(version)[:20]}; "
            f"this lab reads version {FORMAT_VERSION}"
        )
    shapes = meta.get("shapes")
    if not isinstance(shapes, dict) or set(shapes) != set(arrays):
        raise CheckpointError(
            f"checkpoint {path} is inconsistent: its arrays and metadata disagree"
        )
    for k, entry in shapes.items():
        a = arrays[k]
        ok = isinstance(entry, list) and len(entry) == 2 and isinstance(entry[0], list)
        if not ok or list(a.shape) != entry[0] or a.dtype.str != entry[1]:
            raise CheckpointError(f"checkpoint {path} is inconsistent at {k[:80]!r}")
        if k.startswith("p/") and a.dtype.kind != "f":
            raise CheckpointError(
                f"checkpoint {path}: parameter {k[2:].replace(chr(10), '/')[:80]!r} "
                f"has dtype {a.dtype}, not floating point"
            )
    n_opt = meta.get("num_opt_leaves", 0)
    if (isinstance(n_opt, bool) or not isinstance(n_opt, int)
            or sum(k.startswith("o/") for k in arrays) != n_opt
            or any(f"o/{i}" not in arrays for i in range(n_opt))):
        raise CheckpointError(f"checkpoint {path} is inconsistent: optimiser leaves do not match")
    for key in ("config", "counters"):
        if not isinstance(meta.get(key, {}), dict):
            raise CheckpointError(f"checkpoint {path}: {key} is not an object")
    return meta, arrays


def _dtype(x: Any) -> np.dtype:
    return np.dtype(x.dtype) if hasattr(x, "dtype") else np.result_type(x)


def _check_like(path: Path, what: str, got: Any, template: Any) -> Any:
    """`got` has `template`'s tree structure, leaf shapes and leaf dtypes."""
    if _structure(got) != _structure(template):
        raise CheckpointError(f"checkpoint {path}: {what} structure does not match the model")
    for g, t in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(template)):
        if np.shape(g) != np.shape(t):
            raise CheckpointError(
                f"checkpoint {path}: {what} shape {np.shape(g)} does not "
                f"match the model's {np.shape(t)}"
            )
        if _dtype(g) != _dtype(t):
            raise CheckpointError(
                f"checkpoint {path}: {what} dtype {_dtype(g)} does not "
                f"match the model's {_dtype(t)}"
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
    n_opt = meta.get("num_opt_leaves", 0)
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

