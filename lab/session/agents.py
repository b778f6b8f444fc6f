"""Which agent a session acts with, and what a session may ask of it.

Every agent is an `ExplorationAgent` (``name``, ``reset``, ``act``). Some can do more; each
extra ability is a small runtime-checkable Protocol, so the session asks "is it a
`Decoding` agent?" instead of probing attributes by name.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from lab.session.errors import SessionError


@runtime_checkable
class SessionAgent(Protocol):
    """The minimum: `lab.env.ExplorationAgent`."""

    name: str

    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None: ...

    def act(self, obs: dict, info: dict) -> Any: ...


@runtime_checkable
class Decoding(Protocol):
    """An agent whose last search tree's nodes decode into an imagined map and pose."""

    def decode(self, node: int) -> dict: ...


@runtime_checkable
class Checkpointed(Protocol):
    """An agent that saves and loads its parameters (one file, its own format)."""

    def save(self, path: str | Path) -> Any: ...

    def load(self, path: str | Path) -> None: ...


@runtime_checkable
class Trainable(Protocol):
    """An agent that accepts freshly trained parameters of its config ``cfg``."""

    cfg: Any

    def set_params(self, params: Any) -> None: ...


def check_agent(agent: Any) -> SessionAgent:
    """``agent`` if it implements `SessionAgent`, else SessionError."""
    if not isinstance(agent, SessionAgent):
        raise SessionError(
            f"{type(agent).__name__} is not an exploration agent (it needs name, reset and act)"
        )
    return agent


def canonical_name(name: str) -> str:
    """The one spelling of an agent's name on the page, in the CLIs and in JSON: the shipped
    NTS agents are ``nts10`` / ``nts4`` (as `lab eval --agent` and `lab race --agents` take
    them), whatever spelling the agent object carries (``"nts-10"``)."""
    name = str(name)
    m = re.fullmatch(r"nts[-_ ]?(\d+)", name.strip(), flags=re.IGNORECASE)
    return f"nts{int(m.group(1))}" if m else name


def agent_name(agent: SessionAgent) -> str:
    return canonical_name(agent.name)


def frame_size(agent: SessionAgent) -> int | None:
    """The camera frame size a trained agent expects (None: any)."""
    if isinstance(agent, Trainable):
        size = getattr(agent.cfg, "frame_size", None)  # a config may predate frame_size
        return None if size is None else int(size)
    return None


def planner_obstacle(decision: Any) -> Any:
    """The obstacle map an agent hands the planner for this decision, or None."""
    extras = decision.extras or {}
    return extras.get("planner_obstacle")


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


def nts_agent_from_checkpoint(path: str | Path, goals: int | None) -> Any:
    """A fresh NTS agent from a checkpoint file; SessionError on any failure."""
    try:
        from lab.nts import make_agent
    except ImportError as e:
        raise SessionError(f"cannot load {str(path)!r}: lab.nts is not available ({e})") from e
    try:
        return make_agent(checkpoint=str(path), goals=goals)
    except Exception as e:
        raise SessionError(f"cannot load checkpoint {str(path)!r}: {e}") from e


def trained_agent(config: Any, params: Any, goals: int) -> Any:
    """A fresh agent of the config being trained, acting with ``params``: an `ANSAgent` for
    an `ANSConfig`, else an NTS agent."""
    from lab.baselines.ans.config import ANSConfig

    if isinstance(config, ANSConfig):
        from lab.baselines.ans.agent import ANSAgent

        return ANSAgent(params=params, cfg=config)
    from lab.nts import make_agent

    agent = make_agent(config=config, goals=goals)
    agent.set_params(params)
    return agent


def _frontier(goals: int) -> Any:
    from lab.baselines import FrontierAgent

    return FrontierAgent(goals)
