"""`jit_init`: a haiku ``init`` compiled for the one call it gets.

An init is mostly random-number kernels, one per parameter. XLA:CPU's full LLVM optimisation of
those costs seconds for an NTS model (more on a loaded machine), to speed up code that runs
once; its level 1 compiles them two to three times sooner and gives the same values, bit for bit, as
the default level (`tests/test_jit_init.py`; the NTS, toolkit and ANS models' figures in
docs/results.md). Level 0 would be sooner still but changes the values in their last bits.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax

INIT_COMPILER_OPTIONS = {"xla_backend_optimization_level": 1}


def jit_init(init: Callable[..., Any]) -> Callable[..., Any]:
    """``init(rng, *example_inputs) -> params``, jitted with `INIT_COMPILER_OPTIONS`; called
    inside a trace (``jax.eval_shape``, an enclosing jit), the plain ``init``, which the
    enclosing program compiles (compiler options belong to a top-level jit only)."""
    fast = jax.jit(init, compiler_options=INIT_COMPILER_OPTIONS)

    @functools.wraps(init)
    def call(*args: Any, **kwargs: Any) -> Any:
        traced = any(isinstance(x, jax.core.Tracer)
                     for x in jax.tree_util.tree_leaves((args, kwargs)))
        return (init if traced else fast)(*args, **kwargs)

    return call
