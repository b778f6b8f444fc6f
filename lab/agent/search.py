"""Pure search: params, key, root and recurrent_fn in, `PlanOutput` out (mctx underneath)."""

from __future__ import annotations

import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp
import mctx

from lab.agent.types import PlanOutput, SearchConfig


def qtransform_with_floor(tree: mctx.Tree, node_index: Any, *, floor: float) -> jax.Array:
    """mctx's min-max Q normalisation over V(node) and its children -> [A] in [0, 1], with the
    denominator at least ``floor * (1 + |V(node)|)``.

    Plain min-max stretches any spread to [0, 1], so an untrained model's noise-level Q
    differences win over the prior and the search spends nearly all simulations on one
    arbitrary action in every state.
    """
    eps = jnp.maximum(floor * (1.0 + jnp.abs(tree.node_values[node_index])), 1e-8)
    return mctx.qtransform_by_parent_and_siblings(tree, node_index, epsilon=eps)


def run_search(
    params: Any,
    rng: jax.Array,
    root: mctx.RootFnOutput,
    recurrent_fn: Callable,
    search: SearchConfig,
    invalid_actions: Any = None,
    temperature: Any = 1.0,
    dirichlet_fraction: Any = None,
) -> PlanOutput:
    """One batched search.

    root: RootFnOutput(prior_logits [B, A], value [B], embedding [B, ...]).
    invalid_actions: [B, A] bool, True = not allowed (masks the root, as mctx does).
    temperature: muzero: visit-count sampling temperature; gumbel: Gumbel noise scale factor.
    """
    if dirichlet_fraction is None:
        dirichlet_fraction = search.dirichlet_fraction
    if search.policy == "muzero":
        out = mctx.muzero_policy(
            params,
            rng,
            root,
            recurrent_fn,
            search.num_simulations,
            invalid_actions=invalid_actions,
            max_depth=search.max_depth,
            dirichlet_fraction=dirichlet_fraction,
            dirichlet_alpha=search.dirichlet_alpha,
            pb_c_init=search.pb_c_init,
            pb_c_base=search.pb_c_base,
            temperature=temperature,
            qtransform=(functools.partial(qtransform_with_floor, floor=search.q_floor)
                        if search.q_floor > 0 else mctx.qtransform_by_parent_and_siblings),
        )
    else:
        out = mctx.gumbel_muzero_policy(
            params,
            rng,
            root,
            recurrent_fn,
            search.num_simulations,
            invalid_actions=invalid_actions,
            max_depth=search.max_depth,
            max_num_considered_actions=search.max_num_considered_actions,
            gumbel_scale=search.gumbel_scale * temperature,
        )
    tree = out.search_tree
    return PlanOutput(out.action, out.action_weights, tree.node_values[:, 0], tree)
