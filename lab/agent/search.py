"""Pure search: params, key, root and recurrent_fn in, `PlanOutput` out (mctx underneath)."""

from __future__ import annotations

from typing import Any, Callable

import jax
import mctx

from lab.agent.types import PlanOutput, SearchConfig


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
