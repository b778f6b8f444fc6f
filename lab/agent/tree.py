"""A plain-numpy view of one mctx search tree, and decoding of a node's hidden state."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


@dataclasses.dataclass(frozen=True)
class TreeView:
    """One search tree as arrays over its N = num_simulations + 1 nodes.

    The node index equals the mctx node index, so `tree.embeddings[b, node]` is node's hidden
    state. Node 0 is the root; nodes with visits == 0 (other than the root) were never created
    (possible only with max_depth).

    parent [N] int (-1 root), action [N] int (-1 root), visits [N] int, value [N] (node value),
    q [N] (Q of the edge into the node: reward + discount * value; root: its value),
    prior [N] (probability of the edge into the node; root 1), reward [N] (root 0),
    depth [N] int (root 0).
    """

    parent: np.ndarray
    action: np.ndarray
    visits: np.ndarray
    value: np.ndarray
    q: np.ndarray
    prior: np.ndarray
    reward: np.ndarray
    depth: np.ndarray

    @property
    def num_nodes(self) -> int:
        return int(self.parent.shape[0])

    def children(self, node: int) -> np.ndarray:
        """Indices of the created children of `node`."""
        return np.flatnonzero((self.parent == node) & (self.visits > 0))


def tree_view(tree: Any, batch_index: int = 0) -> TreeView:
    """Convert `PlanOutput.tree` (an mctx.Tree) at `batch_index` into a `TreeView`."""
    b = batch_index
    parents = np.asarray(tree.parents[b]).astype(np.int64)  # [N]
    actions = np.asarray(tree.action_from_parent[b]).astype(np.int64)  # [N]
    visits = np.asarray(tree.node_visits[b]).astype(np.int64)
    values = np.asarray(tree.node_values[b], np.float64)
    child_r = np.asarray(tree.children_rewards[b], np.float64)  # [N, A]
    child_d = np.asarray(tree.children_discounts[b], np.float64)
    child_v = np.asarray(tree.children_values[b], np.float64)
    logits = np.asarray(tree.children_prior_logits[b], np.float64)
    probs = np.exp(logits - logits.max(axis=-1, keepdims=True))
    probs /= probs.sum(axis=-1, keepdims=True)

    n = parents.shape[0]
    q = values.copy()
    prior = np.ones(n)
    reward = np.zeros(n)
    parents[0], actions[0] = -1, -1
    for node in range(1, n):  # mctx creates children after their parents
        p, a = parents[node], actions[node]
        if p < 0:
            parents[node], actions[node] = -1, -1
            continue
        reward[node] = child_r[p, a]
        q[node] = child_r[p, a] + child_d[p, a] * child_v[p, a]
        prior[node] = probs[p, a]
    depth = node_depths(parents)
    return TreeView(parents, actions, visits, values, q, prior, reward, depth)


def node_depths(parents: np.ndarray) -> np.ndarray:
    """Depth of every node of one tree from its parent indices. ``parents [N] int -> [N] int``.

    The root (node 0) and never-created nodes (parent -1) get depth 0. mctx creates every
    node after its parent, so one pass in index order suffices.
    """
    parents = np.asarray(parents, np.int64)
    depth = np.zeros(parents.shape[0], np.int64)
    for node in range(1, parents.shape[0]):
        p = parents[node]
        if 0 <= p < node:
            depth[node] = depth[p] + 1
    return depth


def traced_depth(parents: jax.Array, visits: jax.Array) -> jax.Array:
    """`tree_depth` of one tree inside jit: ``parents [N] int, visits [N] -> int32 []``,
    the deepest created node (what self-play records per decision, without a host copy)."""
    def body(node, depth):
        p = parents[node]
        return depth.at[node].set(jnp.where((p >= 0) & (p < node), depth[p] + 1, 0))

    depth = jax.lax.fori_loop(1, parents.shape[0], body, jnp.zeros(parents.shape[0], jnp.int32))
    created = (visits > 0).at[0].set(True)
    return jnp.max(jnp.where(created, depth, 0))


def tree_depth(tree: Any, batch_index: int = 0) -> int:
    """The deepest created node of one mctx search tree (root 0, root children 1, ...).

    `tree`: `PlanOutput.tree` (an mctx.Tree with batch axis B); nodes never created by the
    search (``node_visits == 0``, possible with max_depth) do not count.
    """
    parents = np.asarray(tree.parents[batch_index])  # [N]
    visits = np.asarray(tree.node_visits[batch_index])  # [N]
    depth = node_depths(parents)
    created = visits > 0
    created[0] = True
    return int(depth[created].max())


def node_embedding(tree: Any, node: int, batch_index: int = 0) -> Any:
    """The hidden state of `node` with a batch axis of 1: leaves [1, ...]."""
    return jax.tree_util.tree_map(lambda e: e[batch_index, node][None], tree.embeddings)


def decode_node(
    model: Any, params: Any, tree: Any, node: int, head_name: str, batch_index: int = 0
) -> Any:
    """Apply the extra head `head_name` of `model` to one node's hidden state (no batch axis)."""
    out = model.apply_head(params, head_name, node_embedding(tree, node, batch_index))
    return jax.tree_util.tree_map(lambda x: np.asarray(x[0]), out)
