"""Shared NTS fixtures (the persistent XLA cache is the suite's, `tests/conftest.py`)."""

from __future__ import annotations

import pytest

from lab.nts.config import make_config

from .nts_helpers import TINY


@pytest.fixture(scope="session")
def tiny_cfg():
    return make_config(TINY)
