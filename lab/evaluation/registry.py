"""Agents by name: "random", "frontier", "utility" and (lazily, from `lab.nts`) the NTS
agents, and the pose estimator each kind has under pose noise (`default_pose_estimator`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

# "nts" is NTS with the ``goals`` given (default 10); "nts10" / "nts4" the shipped agents;
# "ans" ANS's global policy (`lab.baselines.ans`, the shipped ans.ckpt).
AGENTS = ("random", "frontier", "utility", "nts", "nts10", "nts4", "ans")
CLASSICAL = ("random", "frontier", "utility")
# What can refine a drifting pose under noise (`lab.evaluation.cli.estimator_option`): none (the
# raw odometry, an ablation), the scan matcher, the learned frame-to-frame network, the truth.
POSE_ESTIMATORS = ("none", "scan", "learned", "true")
# Under noise each kind has its own estimator, as a robot has one: an NTS agent its learned
# SLAM module (the frame-to-frame network, `lab.nts.pose_net`; what `lab train --noise` trains
# NTS with, `lab.nts.config.NOISE_POSE_ESTIMATOR`), a classical agent the scan matcher.
NTS_POSE_ESTIMATOR = "learned"
CLASSICAL_POSE_ESTIMATOR = "scan"


def is_nts(name: str) -> bool:
    """Whether `make_agent(name)` builds an NTS agent (a name or a checkpoint file)."""
    return name.startswith("nts") and name in AGENTS or name.endswith(".ckpt")


def default_pose_estimator(name: str) -> str:
    """The pose estimator agent ``name`` (an `AGENTS` name or an NTS checkpoint file) refines
    its odometry with under noise: "learned" for NTS and ANS (the same learned SLAM module, so
    that the two learned agents differ only in how they choose goals), "scan" for the
    classical agents; ValueError for an unknown name."""
    if is_nts(name) or name == "ans":
        return NTS_POSE_ESTIMATOR
    if name in CLASSICAL:
        return CLASSICAL_POSE_ESTIMATOR
    raise ValueError(f"unknown agent {name!r}; choose one of {', '.join(AGENTS)} or an NTS "
                     "checkpoint file (*.ckpt)")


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
    if name == "ans" or (name.endswith(".ckpt") and _is_ans_file(name)):
        return _ans_agent(name, search, kw.get("seed", 0))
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


def _is_ans_file(path: str) -> bool:
    from lab.baselines.ans.checkpoint import is_ans_checkpoint

    return is_ans_checkpoint(path)


def _ans_agent(name: str, search: dict, seed: Any):
    """ANS's global policy from the shipped ans.ckpt ("ans") or an ANS checkpoint file; its
    one acting setting is ``sample`` (default True: draw goals from the policy;
    ``ans:sample=False``: its most probable goal)."""
    if set(search) - {"sample"}:
        raise ValueError("the ans agent does not search; --set search.* is for NTS "
                         "(ans takes only ans:sample=True|False)")
    sample = search.get("sample", True)
    if not isinstance(sample, bool):
        raise ValueError(f"ans:sample must be True or False, got {sample!r}")
    from lab.baselines.ans import ANSCheckpointError
    from lab.baselines.ans.agent import ANSAgent

    try:
        return ANSAgent(checkpoint=None if name == "ans" else Path(name), sample=sample,
                        seed=seed)
    except ANSCheckpointError as e:  # one clear line on the CLI
        raise ValueError(f"cannot load the ANS agent {name}: {e}") from None
