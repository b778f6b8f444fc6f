"""Suite-wide: one persistent XLA cache for the run's processes, and the grouping that lets
`make test` spread the tests over the machine's cores (pytest-xdist, ``--dist loadgroup``).

Most of the suite's time is XLA compiling small networks, often the same one in several
tests: with the cache each program compiles once per run and every later test, worker or
subprocess loads it. The cache lives in the checkout (``.xla-cache/``, ignored by git), so a
fresh clone starts empty and a developer's reruns start warm.

Tests of one module run in one worker (their module-scoped fixtures are built once), and the
modules that start Ray clusters run one after another in the same worker.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

CACHE = Path(__file__).resolve().parents[1] / ".xla-cache"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
if os.environ.get("PYTEST_XDIST_WORKER") and "XLA_FLAGS" not in os.environ:
    # a worker per core: one XLA thread each, or the two workers' thread pools fight over both
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
RAY_MODULES = ("test_ray", "test_ray_cluster", "test_ray_train", "test_training_actors",
               "test_train_actors", "test_ray_vector_env")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            module = Path(str(item.fspath)).stem
            group = "ray" if module in RAY_MODULES else str(item.fspath)
            item.add_marker(pytest.mark.xdist_group(group))
