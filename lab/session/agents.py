"""Which agent a session acts with: the shipped NTS agent, else the frontier baseline."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lab.session.errors import SessionError


def default_agent(goals: int, checkpoint: str | Path | None = None) -> tuple[Any, str]:
    """-> (agent, note). The note says why a fallback was taken ("" when NTS loaded).

    With an explicit ``checkpoint`` a failure is an error; without one, a missing NTS package
    or shipped checkpoint falls back to `lab.baselines.FrontierAgent`.
    """
    try:
        from lab.nts import make_agent
    except ImportError as e:
        if checkpoint is not None:
            raise SessionError(
                f"cannot load checkpoint {str(checkpoint)!r}: lab.nts is not available ({e})"
            ) from e
        return _frontier(goals), f"NTS agent not available ({e}); acting with the frontier baseline"
    try:
        return make_agent(
            checkpoint=None if checkpoint is None else str(checkpoint), goals=goals
        ), ""
    except Exception as e:  # CheckpointError, FileNotFoundError, a goals/checkpoint mismatch
        if checkpoint is not None:
            raise SessionError(f"cannot load checkpoint {str(checkpoint)!r}: {e}") from e
        return _frontier(
            goals
        ), f"no usable shipped NTS checkpoint ({e}); acting with the frontier baseline"


def nts_agent_from_checkpoint(path: str | Path, goals: int) -> Any:
    """A fresh NTS agent from a checkpoint file; SessionError on any failure."""
    try:
        from lab.nts import make_agent
    except ImportError as e:
        raise SessionError(f"cannot load {str(path)!r}: lab.nts is not available ({e})") from e
    try:
        return make_agent(checkpoint=str(path), goals=goals)
    except Exception as e:
        raise SessionError(f"cannot load checkpoint {str(path)!r}: {e}") from e


def _frontier(goals: int) -> Any:
    from lab.baselines import FrontierAgent

    return FrontierAgent(goals)
