"""Fixtures for the lab.agent tests (helpers live in agent_helpers.py)."""

from .agent_helpers import tiny_model, tiny_train  # noqa: F401
