"""ANS checkpoints: parameters, optional optimiser state, the `ANSConfig` and counters in one
pickle-free ``.npz``, written atomically.

The layout is `lab.agent.checkpoint`'s (arrays ``p/<module>\\n<name>``, ``o/<i>`` and a JSON
``__meta__`` with ``format_version`` 1, ``config``, ``counters``, the optimiser's structure and
every array's shape and dtype), with ``config = {"kind": "ans", "ans": ANSConfig.to_dict()}``;
it is written and read here because `lab.baselines` does not import `lab.agent`. Reading goes
through `lab.safezip` under `lab.limits`' bounds, and every failure is one
`ANSCheckpointError` line, raised before the caller's state changes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np

from lab import limits, safezip
from lab.baselines.ans.config import ANSConfig, ConfigError, config_from_dict

FORMAT_VERSION = 1
_META = "__meta__"


class ANSCheckpointError(ValueError):
    """An ANS checkpoint cannot be read or does not fit the model; the message is one line."""


def _structure(tree: Any) -> str:
    return str(jax.tree_util.tree_structure(tree))


def save_ans(path: str | os.PathLike, params: Any, cfg: ANSConfig, opt_state: Any = (),
             counters: dict | None = None) -> Path:
    """Write ``path`` atomically (a temporary file, then a rename)."""
    path = Path(path)
    params, opt_state = jax.device_get(params), jax.device_get(opt_state)
    arrays = {f"p/{m}\n{n}": np.asarray(v) for m, leaves in params.items()
              for n, v in leaves.items()}
    opt_leaves = jax.tree_util.tree_leaves(opt_state)
    arrays.update({f"o/{i}": np.asarray(v) for i, v in enumerate(opt_leaves)})
    meta = {"format_version": FORMAT_VERSION,
            "config": {"kind": "ans", "ans": cfg.to_dict()},
            "counters": dict(counters or {}),
            "opt_structure": _structure(opt_state), "num_opt_leaves": len(opt_leaves),
            "shapes": {k: [list(v.shape), v.dtype.str] for k, v in arrays.items()}}
    arrays[_META] = np.array(json.dumps(meta))
    return safezip.write_npz(path, arrays)


def _allowed(key: str) -> bool:
    return (key == _META or (key.startswith("p/") and "\n" in key)
            or (key.startswith("o/") and key[2:].isdigit()))


def _read(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    try:
        found = path.is_file()
    except (OSError, ValueError):
        found = False
    if not found:
        raise ANSCheckpointError(f"checkpoint not found: {str(path)[:200]}")
    where = f"checkpoint {str(path)[:200]}"
    try:
        with open(path, "rb") as fp:
            arrays = safezip.read_npz(
                fp, where, ANSCheckpointError, max_entries=limits.MAX_CHECKPOINT_ENTRIES,
                max_member=limits.MAX_NPZ_MEMBER_BYTES, max_total=limits.MAX_CHECKPOINT_BYTES,
                allowed=_allowed)
    except OSError as e:
        raise ANSCheckpointError(f"{where} is unreadable: {e.strerror or type(e).__name__}"
                                 ) from None
    raw = arrays.pop(_META, None)
    if raw is None or raw.ndim != 0 or raw.dtype.kind != "U":
        raise ANSCheckpointError(f"{where} has no readable metadata (not an ANS checkpoint)")
    text = str(raw)
    if len(text) > limits.MAX_META_BYTES:
        raise ANSCheckpointError(f"{where} has {len(text):,} characters of metadata")
    depth = 0
    for ch in text:  # bound nesting before json recurses
        depth += (ch in "[{") - (ch in "]}")
        if depth > limits.MAX_JSON_DEPTH:
            raise ANSCheckpointError(f"{where} has metadata nested too deep")
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as e:
        raise ANSCheckpointError(f"{where} has unreadable metadata: {str(e)[:80]}") from None
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        raise ANSCheckpointError(f"{where} has metadata of another format")
    shapes = meta.get("shapes")
    if not isinstance(shapes, dict) or set(shapes) != set(arrays):
        raise ANSCheckpointError(f"{where} is inconsistent: its arrays and metadata disagree")
    for k, entry in shapes.items():
        a = arrays[k]
        if (not isinstance(entry, list) or len(entry) != 2 or list(a.shape) != entry[0]
                or a.dtype.str != entry[1]):
            raise ANSCheckpointError(f"{where} is inconsistent at {k[:80]!r}")
    return meta, arrays


def load_ans(path: str | os.PathLike, opt_state_template: Any = None
             ) -> tuple[ANSConfig, Any, Any, dict]:
    """-> (cfg, params, opt_state, counters). ``opt_state`` is rebuilt on the template's
    structure when one is given (else ``None``). ANSCheckpointError on any problem: a missing,
    truncated or foreign file, a bad config, parameters that do not fit the config's network
    or are not finite, an optimiser state of another optimiser."""
    from lab.baselines.ans.network import init_params  # haiku only when a file is read

    path = Path(path)
    where = f"checkpoint {str(path)[:200]}"
    meta, arrays = _read(path)
    config = meta.get("config")
    if not isinstance(config, dict) or config.get("kind") != "ans":
        raise ANSCheckpointError(f"{where} is not an ANS checkpoint (no ANS config)")
    try:
        cfg = config_from_dict(config.get("ans"))
    except ConfigError as e:
        raise ANSCheckpointError(f"{where}: {e}") from None
    params: dict[str, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        if key.startswith("p/"):
            module, name = key[2:].split("\n", 1)
            params.setdefault(module, {})[name] = value
    want = jax.eval_shape(lambda: init_params(cfg, jax.random.PRNGKey(0)))
    if _structure(params) != _structure(want):
        raise ANSCheckpointError(f"{where}: parameters do not match the ANS network of its "
                                 "config")
    for got, exp in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(want)):
        if got.shape != tuple(exp.shape) or got.dtype != np.dtype(exp.dtype):
            raise ANSCheckpointError(f"{where}: a parameter has shape {got.shape} and dtype "
                                     f"{got.dtype}, the network expects {tuple(exp.shape)} "
                                     f"{np.dtype(exp.dtype)}")
        if not np.all(np.isfinite(got)):
            raise ANSCheckpointError(f"{where}: parameters hold NaN or infinite values")
    opt_state = None
    if opt_state_template is not None:
        n_opt = meta.get("num_opt_leaves")
        leaves = [arrays.get(f"o/{i}") for i in range(n_opt if isinstance(n_opt, int) else 0)]
        template_leaves = jax.tree_util.tree_leaves(opt_state_template)
        if (meta.get("opt_structure") != _structure(opt_state_template)
                or len(leaves) != len(template_leaves)
                or any(a is None or a.shape != np.shape(t)
                       for a, t in zip(leaves, template_leaves))):
            raise ANSCheckpointError(f"{where}: no optimiser state of this optimiser "
                                     "(a parameters-only file, or another optimiser)")
        treedef = jax.tree_util.tree_structure(opt_state_template)
        opt_state = jax.tree_util.tree_unflatten(treedef, leaves)
    counters = meta.get("counters")
    return cfg, params, opt_state, counters if isinstance(counters, dict) else {}


def is_ans_checkpoint(path: str | os.PathLike) -> bool:
    """Whether ``path`` reads as a checkpoint whose config is an ANS one (False for any file
    that is not, unreadable ones included: the caller then tries its other formats)."""
    try:
        meta, _ = _read(Path(path))
    except ANSCheckpointError:
        return False
    config = meta.get("config")
    return isinstance(config, dict) and config.get("kind") == "ans"
