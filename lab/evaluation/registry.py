"""Agents by name: "random", "frontier", "utility" and (lazily, from `lab.nts`) the NTS
agents."""

from __future__ import annotations

from pathlib import Path
from typing import Any

# "nts" is NTS with the ``goals`` given (default 10); "nts10" / "nts4" the shipped agents.
AGENTS = ("random", "frontier", "utility", "nts", "nts10", "nts4")
CLASSICAL = ("random", "frontier", "utility")


def is_nts(name: str) -> bool:
    """Whether `make_agent(name)` builds an NTS agent (a name or a checkpoint file)."""
    return name.startswith("nts") and name in AGENTS or name.endswith(".ckpt")


def make_agent(name: str, **kw: Any):
    """Build an `ExplorationAgent` by name.

    Args:
      name: one of `AGENTS`, or the path of an NTS checkpoint (``*.ckpt``).
      kw: ``goals`` (G, default 10; "nts10" / "nts4" fix it), ``seed`` (random/frontier),
        ``checkpoint`` (for "nts"; None = the shipped one), ``search`` (NTS: settings that
        replace the checkpoint's search and acting ones, `lab.nts.make_agent`). Unused keys
        are ignored.
    Raises:
      ValueError for an unknown name, a search setting given to an agent that does not
      search, or an NTS checkpoint or setting that cannot be used.
    """
    goals = int(kw.get("goals") or 10)
    search = kw.get("search") or {}
    if name in CLASSICAL:
        if search:
            raise ValueError(f"the {name} agent does not search; --set search.* is for NTS")
        from lab.baselines import FrontierAgent, RandomAgent, UtilityFrontierAgent

        cls = {"random": RandomAgent, "frontier": FrontierAgent,
               "utility": UtilityFrontierAgent}[name]
        return cls(goals=goals, seed=kw.get("seed", 0))
    if not is_nts(name):
        raise ValueError(f"unknown agent {name!r}; choose one of {', '.join(AGENTS)} or an NTS "
                         "checkpoint file (*.ckpt)")
    try:
        from lab import nts
    except ModuleNotFoundError as e:
        raise ValueError(f"the NTS agent is not available ({e})") from None
    from lab.agent import CheckpointError

    checkpoint = kw.get("checkpoint")
    if name.endswith(".ckpt"):
        checkpoint, goals = Path(name), None
    elif name != "nts":
        goals = int(name[3:])
    elif checkpoint is not None and not kw.get("goals"):
        goals = None  # the file's
    try:
        return nts.make_agent(checkpoint=checkpoint, goals=goals, search=search)
    except (CheckpointError, nts.ConfigError) as e:  # one clear line on the CLI
        raise ValueError(f"cannot load the NTS agent {name}: {e}") from None
