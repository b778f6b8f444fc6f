"""Pure converters from agent and env outputs to the plain arrays a snapshot carries."""

from __future__ import annotations

from typing import Any

import numpy as np

TREE_FIELDS = ("parent", "action", "visits", "value", "q", "prior", "reward", "depth")


def tree_arrays(tree: Any) -> dict[str, np.ndarray] | None:
    """A `lab.agent.TreeView` (or anything with its fields) -> dict of numpy copies.

    Every array is ``[N]``; node 0 is the root (``parent == -1``, ``action == -1``).
    Fields a tree lacks are left out, except ``depth``, which is derived from ``parent``.
    """
    if tree is None:
        return None
    out: dict[str, np.ndarray] = {}
    for name in TREE_FIELDS:
        value = getattr(tree, name, None)
        if value is not None:
            out[name] = np.array(value, copy=True)
    if "parent" not in out:
        return None
    if "depth" not in out:
        out["depth"] = node_depths(out["parent"])
    return out


def node_depths(parent: np.ndarray) -> np.ndarray:
    """Depth of each node from its parent index (root 0). ``parent [N] -> [N]``.

    Unreachable entries (e.g. unexpanded slots with parent -1 besides the root) get depth 0.
    """
    n = parent.shape[0]
    depth = np.zeros(n, np.int64)
    for i in range(n):
        d, j, hops = 0, i, 0
        while j > 0 and parent[j] >= 0 and hops <= n:
            j = int(parent[j])
            d += 1
            hops += 1
        depth[i] = d
    return depth


def expanded_nodes(tree: dict[str, np.ndarray]) -> np.ndarray:
    """Indices of the nodes the search actually created: the root and nodes with a parent."""
    parent = tree["parent"]
    keep = parent >= 0
    keep[0] = True
    if "visits" in tree:
        keep &= (tree["visits"] > 0) | (np.arange(parent.shape[0]) == 0)
    return np.flatnonzero(keep)


def as_pose(value: Any) -> np.ndarray:
    """Any ``(x, y, heading)`` -> ``[3] float64``."""
    return np.asarray(value, np.float64).reshape(3).copy()


def as_path(value: Any, width: int) -> np.ndarray:
    """A list of points -> ``[n, width] float64`` (``[0, width]`` for None/empty)."""
    if value is None:
        return np.zeros((0, width))
    arr = np.asarray(value, np.float64)
    if arr.size == 0:
        return np.zeros((0, width))
    return arr.reshape(-1, arr.shape[-1])[:, :width].copy()
