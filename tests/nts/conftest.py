"""Shared NTS fixtures; a persistent XLA cache so the same network compiles once per machine."""

from __future__ import annotations

import tempfile
from pathlib import Path

import jax
import pytest

from lab.nts.config import make_config

from .nts_helpers import TINY

# Several tests build identical learners/searches: with the cache their XLA programs
# compile once (compile time dominates these tests on a 2-core CPU).
jax.config.update("jax_compilation_cache_dir",
                  str(Path(tempfile.gettempdir()) / "nts-lab-xla-cache"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


@pytest.fixture(scope="session")
def tiny_cfg():
    return make_config(TINY)
