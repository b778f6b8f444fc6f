"""The parameters half of `Session` (a mixin using the session's lock, agent and episode):
saving and loading checkpoints, and swapping in parameters from background training.

A checkpoint is read and checked outside the session lock (into a copy of the agent, or a
fresh agent), and only the swap happens under it: other callers' snapshots and steps never
wait for a file being parsed.
"""

from __future__ import annotations

import copy
import logging
from pathlib import Path
from typing import Any

from lab.session.agents import (
    Checkpointed,
    Trainable,
    nts_agent_from_checkpoint,
    trained_agent,
)
from lab.session.errors import SessionError
from lab.session.saving import clean_stale_tmp, prepare_overwrite, restore_mode
from lab.session.validators import as_path, shown

log = logging.getLogger(__name__)

TRAINED = "this session's training"  # `agent_from` once trained parameters act


class AgentParameters:
    """Mixed into `Session`."""

    def save(self, path: str | Path, force: bool = False) -> Path:
        """Write the acting agent's parameters to ``path`` (atomic, by the agent's own format).

        An existing file is replaced only if it is a lab checkpoint (any file with
        ``force=True``), and keeps its mode; stale temporary files of interrupted saves to
        ``path`` are removed.
        """
        path = as_path(path, "checkpoint path")
        with self._lock:
            if not isinstance(self._agent, Checkpointed):
                raise SessionError(f"agent {self.agent_name!r} has no parameters to save")
            if not path.parent.is_dir():
                raise SessionError(f"folder {shown(str(path.parent))} does not exist")
            mode = prepare_overwrite(path, force=bool(force))
            clean_stale_tmp(path)
            self._apply_pending_params()
            try:
                written = self._agent.save(str(path))
            except Exception as e:
                raise SessionError(f"cannot save checkpoint to {shown(str(path))}: {e}") from e
            written = Path(written) if isinstance(written, (str, Path)) else path
            restore_mode(written, mode)
            return written

    def load(self, path: str | Path) -> dict:
        """Act with the parameters in ``path``; the agent is unchanged if the file is bad.

        An agent without `load` (e.g. the frontier fallback) is replaced by an NTS agent
        built from the checkpoint. Refused while training runs (it would overwrite them).
        The file is parsed outside the session lock; if the agent was replaced meanwhile
        (another load, trained parameters of another model), nothing is loaded.
        """
        path = as_path(path, "checkpoint path")
        with self._lock:
            self._check_loadable()
            agent, version = self._agent, self._version
        if not path.is_file():
            raise SessionError(f"checkpoint {str(path)!r} does not exist")
        fresh = self._read_checkpoint(agent, path)  # the parse: no lock held
        with self._lock:
            self._check_loadable()
            if self._agent is not agent:
                raise SessionError(
                    f"the agent changed while {shown(str(path))} was read: nothing loaded"
                )
            if not isinstance(agent, Checkpointed) or self._version != version:
                # A new agent, or the episode moved on while the copy was loading: its
                # memory of the episode starts again from the current observation.
                ep = self._episode
                fresh.reset(ep.obs, ep.info, seed=ep.seed)
            self._agent = fresh
            self.agent_note = ""
            self.agent_from = path.name  # the header names the file the agent now acts with
            self._pending_params = None  # what was trained before is superseded by the file
            self._version += 1
            summary = self.summary()
        self._notify("agent")
        return summary

    def _check_loadable(self) -> None:
        self._check_open()
        if self.train.active:
            raise SessionError("stop training before loading a checkpoint")

    def _read_checkpoint(self, agent: Any, path: Path) -> Any:
        """The agent to act with after loading ``path``: ``agent`` untouched plus the file read
        into a shallow copy of it (its `load` rebinds what it changes, so the acting agent is
        not touched), or a new NTS agent for an agent without parameters. SessionError only."""
        if not isinstance(agent, Checkpointed):
            return nts_agent_from_checkpoint(path, self.goals)
        try:
            fresh = copy.copy(agent)
        except Exception as e:
            raise SessionError(f"agent {self.agent_name!r} cannot load beside itself: {e}") from e
        try:
            fresh.load(str(path))
        except Exception as e:
            raise SessionError(f"cannot load checkpoint {str(path)!r}: {e}") from e
        return fresh

    def _receive_params(self, params: Any, config: Any) -> None:
        # From the trainer thread: swapped in at the start of the next decision, under the lock.
        self._pending_params = (params, config)

    def _apply_pending_params(self) -> None:
        pending, self._pending_params = self._pending_params, None
        if pending is None:
            return
        params, config = pending
        if isinstance(self._agent, Trainable) and self._agent.cfg == config:
            try:
                self._agent.set_params(params)
                self.agent_from = TRAINED
                return
            except Exception as e:  # shapes that do not fit: build an agent of the trained config
                log.info("trained parameters do not fit the acting agent (%s); switching agent", e)
        # The acting agent is another model (or the frontier fallback): act with an agent of
        # the config being trained (NTS or ANS).
        try:
            agent = trained_agent(config, params, self.goals)
        except Exception as e:
            log.warning("cannot act with the trained parameters: %s", e)
            return
        ep = self._episode
        agent.reset(ep.obs, ep.info, seed=ep.seed)
        self._agent = agent
        self.agent_note = ""
        self.agent_from = TRAINED
