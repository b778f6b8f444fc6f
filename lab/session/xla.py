"""Process setting for an interactive lab: one CPU thread per XLA computation.

On a small CPU (the 2-core target) XLA's default splits every computation over all cores,
so a training update and the actor's search fight for both; with one thread each, the
trainer thread and the acting thread get a core apiece, and a batch-1 search is no slower
(measured by `lab bench ui`). Must run before JAX starts its CPU backend.
"""

from __future__ import annotations

import os

SINGLE_THREAD_FLAGS = ("--xla_cpu_multi_thread_eigen=false", "intra_op_parallelism_threads=1")


def prefer_single_threaded_xla() -> bool:
    """Add the single-thread XLA flags to ``XLA_FLAGS`` unless JAX's backend already started
    or the user set those flags themselves. Returns True if the flags are (now) in effect."""
    try:
        from jax._src import xla_bridge

        if getattr(xla_bridge, "_backends", None):
            return all(f in os.environ.get("XLA_FLAGS", "") for f in SINGLE_THREAD_FLAGS)
    except ImportError:  # JAX moved its internals: setting the variable early is still right
        pass
    current = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_multi_thread_eigen" in current or "intra_op_parallelism_threads" in current:
        return all(f in current for f in SINGLE_THREAD_FLAGS)
    os.environ["XLA_FLAGS"] = " ".join([current, *SINGLE_THREAD_FLAGS]).strip()
    return True
