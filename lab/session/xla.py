"""Process settings for an interactive lab: one CPU thread per XLA computation, and a
persistent cache of compiled programs under LAB_HOME.

On a small CPU (the 2-core target) XLA's default splits every computation over all cores,
so a training update and the actor's search fight for both; with one thread each, the
trainer thread and the acting thread get a core apiece, and a batch-1 search is no slower
(measured by `lab bench ui`). Must run before JAX starts its CPU backend.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

log = logging.getLogger(__name__)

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


CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"


def compilation_cache_dir() -> Path:
    """Where the lab keeps compiled XLA programs: ``$JAX_COMPILATION_CACHE_DIR`` when the user
    (or the test suite) set it, else ``$LAB_HOME/xla-cache``."""
    from lab.paths import lab_home

    chosen = os.environ.get(CACHE_ENV)
    return Path(chosen) if chosen else lab_home() / "xla-cache"


def enable_compilation_cache() -> Path | None:
    """Turn on JAX's persistent compilation cache at `compilation_cache_dir` (idempotent).

    Compiling the training update takes minutes on a small CPU; with the cache only the first
    run of a program on this machine pays it, and later runs (and later sessions) load it.
    A folder the user chose (the variable, which JAX reads itself, or ``jax.config``) is kept.
    Returns the folder in use, or None when JAX is not installed or refuses the setting."""
    folder = compilation_cache_dir()
    try:
        import jax
    except ImportError:
        return None
    if os.environ.get(CACHE_ENV):
        return folder
    try:
        current = jax.config.jax_compilation_cache_dir
        if current:  # set in this process already (by the user, or an earlier call)
            return Path(current)
        folder.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(folder))
    except (OSError, AttributeError) as e:  # a read-only home: compile every time, as before
        log.warning("no persistent XLA cache at %s: %s", folder, e)
        return None
    return folder
