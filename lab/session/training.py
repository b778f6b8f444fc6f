"""Background training for a session: one thread running `lab.nts.train` (NTS) or
`lab.baselines.ans.trainer.train` (ANS), steered from any thread through one
`lab.agent.TrainControl`.

The trainer hands every new set of parameters to the session (which swaps them into its
acting agent before its next decision) and yields to the actor: while the session is taking a
decision, the trainer waits at its next pause point, and its thread runs at a lower OS
priority, so that a `Step` during training stays close to its idle time.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lab.session.errors import SessionError
from lab.session.validators import shown
from lab.session.xla import enable_compilation_cache

# How long the trainer waits for one decision to finish before it goes on anyway (no deadlock
# if an act hangs, no starvation of training by a fast Run loop).
_YIELD_TIMEOUT_S = 2.0
_TRAINER_NICE = 10
_HISTORY_CAP = 5000
AGENTS = ("nts", "ans")  # what `Training.start` trains


def _plain(value: Any) -> Any:
    """Metrics -> JSON-friendly numbers (JAX/numpy scalars become floats)."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


class Training:
    """Start, pause, resume, stop and watch one background training run.

    Args:
      on_params: called from the trainer thread as ``on_params(params, config)`` with each
        new parameter set and the resolved config they belong to (`lab.nts.NTSConfig` or
        `lab.baselines.ans.ANSConfig`).
      on_event: called (no arguments) after every metrics record and state change.
      default_out_dir: where runs go when `start` is given no ``out_dir``.
      goals: G of the session; the trained agent must act on the same goal grid.
    """

    def __init__(
        self,
        on_params: Callable[[Any, Any], None],
        on_event: Callable[[], None],
        default_out_dir: Callable[[], Path],
        goals: int,
    ):
        self._goals = int(goals)
        self._cfg: Any = None
        self._on_params_cb = on_params
        self._on_event = on_event
        self._default_out_dir = default_out_dir
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._control: Any = None
        self._state = "idle"  # idle | running | paused | finished | stopped | failed
        self._error: str | None = None
        self._history: list[dict[str, Any]] = []
        self._param_rounds = 0  # parameter sets handed to the session so far
        self._config: Any = None
        self._agent: str | None = None  # the agent the latest run trains
        self._out_dir: Path | None = None
        self._started_at: float | None = None
        self._ended_at: float | None = None
        self._first_update_at: float | None = None  # when the run's first update was reported
        self._resume = False
        self._actor = threading.Condition()
        self._actor_busy = 0  # decisions / page updates in progress (any thread)
        # NTS train kwargs every NTS start gets unless it names them (`lab serve
        # --train-actors`); ANS has no such options
        self.defaults: dict[str, Any] = {}

    # -- the actor side ------------------------------------------------------------------
    @contextlib.contextmanager
    def yield_to_actor(self):
        """Held while the session takes a decision or a view pushes it (re-entrant, any thread):
        the trainer waits at its next pause point until nobody holds it."""
        with self._actor:
            self._actor_busy += 1
        try:
            yield
        finally:
            with self._actor:
                self._actor_busy -= 1
                if self._actor_busy == 0:
                    self._actor.notify_all()

    def _yield(self) -> None:
        with self._actor:
            self._actor.wait_for(lambda: self._actor_busy == 0, _YIELD_TIMEOUT_S)

    # -- controls ------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        """True while a run is running or paused (its thread is alive)."""
        return self._thread is not None and self._thread.is_alive()

    def start(
        self,
        config: str | dict | None = None,
        *,
        agent: str = "nts",
        out_dir: str | Path | None = None,
        resume: bool = False,
        **train_kwargs: Any,
    ) -> dict:
        """Start training ``agent`` ("nts" or "ans") in the background; returns `status()`.

        NTS: ``config`` is a preset name or a dict (None: "small"); ``train_kwargs`` go to
        `lab.nts.train` (e.g. ``scenes=[...]``, ``max_minutes=...``).
        ANS: ``config`` is a dict of `lab.baselines.ans.ANSConfig` fields (None: the shipped
        recipe) and ``train_kwargs`` more of them (e.g. ``max_minutes=...``); G is the
        session's.

        Raises SessionError if a run is active, the agent is unknown or not available, or the
        config is invalid; nothing changes then.
        """
        with self._lock:
            if self.active:
                raise SessionError("training is already running: stop it before starting another")
            if not isinstance(agent, str) or agent.strip().lower() not in AGENTS:
                raise SessionError(
                    f"unknown agent to train {shown(agent)}: choose {' or '.join(AGENTS)}"
                )
            agent = agent.strip().lower()
            if config is not None and not isinstance(config, (str, dict)):
                raise SessionError(
                    f"training config must be a name or a dict, not {type(config).__name__}"
                )
            try:
                from lab.agent import TrainControl
            except ImportError as e:
                raise SessionError(f"training needs lab.agent, which is not available: {e}") from e
            if agent == "nts":
                config = "small" if config is None else config
                train_fn, cfg = _nts_run(config, self._goals)
                train_kwargs = {**self.defaults, **train_kwargs}
            else:
                train_fn, cfg = _ans_run(config, self._goals, train_kwargs)
                train_kwargs = _ans_estimator(cfg)  # the rest is folded into cfg
            enable_compilation_cache()  # the first update's compile, once per machine
            out = Path(out_dir) if out_dir is not None else self._default_out_dir()
            control = _yielding_control(TrainControl, self._yield)
            self._control = control
            self._state = "running"
            self._error = None
            self._history = []
            self._param_rounds = 0
            self._config = config if isinstance(config, (str, type(None))) else dict(config)
            self._agent = agent
            self._cfg = cfg
            self._out_dir = out
            self._started_at = time.time()
            self._ended_at = None
            self._first_update_at = None
            self._resume = bool(resume)
            self._thread = threading.Thread(
                target=self._run,
                args=(train_fn, cfg, out, control, resume, train_kwargs),
                name="lab-train",
                daemon=True,
            )
            self._thread.start()
        self._on_event()
        return self.status()

    def pause(self) -> dict:
        with self._lock:
            if not self.active or self._state != "running":
                raise SessionError(f"training is not running (it is {self._state})")
            self._control.pause()
            self._state = "paused"
        self._on_event()
        return self.status()

    def resume(self) -> dict:
        with self._lock:
            if not self.active or self._state != "paused":
                raise SessionError(f"training is not paused (it is {self._state})")
            self._control.resume()
            self._state = "running"
        self._on_event()
        return self.status()

    def stop(self, timeout: float = 120.0) -> dict:
        """Ask the run to stop and wait up to ``timeout`` seconds for its thread to end."""
        with self._lock:
            if not self.active:
                raise SessionError(f"training is not running (it is {self._state})")
            control, thread = self._control, self._thread
            control.stop()
            if getattr(control, "paused", False):
                control.resume()  # a paused trainer must wake up to see the stop
        thread.join(timeout)
        if thread.is_alive():
            raise SessionError(
                f"training did not stop within {timeout:.0f} s; "
                f"it will stop at its next pause point"
            )
        return self.status()

    def status(self) -> dict:
        """Plain dict: state, agent (the one the latest run trains: "nts", "ans"; None before
        any), phase (`phase`), demonstrations (whether this run starts by
        collecting them), trainer_state, error, config, progress in [0, 1], env_steps, updates
        (as last reported by the trainer), param_rounds (parameter sets handed over), elapsed_s,
        first_update_s (start to first update, None before it), latest metrics and the metrics
        history."""
        with self._lock:
            control_status: dict = {}
            if self._control is not None:
                try:
                    control_status = dict(self._control.status())
                except Exception:  # a status read must never break the page
                    control_status = {}
            end = self._ended_at or time.time()
            latest = self._history[-1] if self._history else control_status.get("metrics") or {}
            updates = int(control_status.get("updates", 0) or 0)
            if updates and self._first_update_at is None:
                self._first_update_at = time.time()
            return {
                "state": self._state,
                "agent": self._agent,
                "phase": phase(self._state, self._first_update_at is not None),
                "demonstrations": self._demonstrations(),
                "first_update_s": None if self._first_update_at is None or self._started_at is None
                else self._first_update_at - self._started_at,
                "error": self._error,
                "config": self._config
                if isinstance(self._config, (str, type(None)))
                else dict(self._config),
                "config_name": None if self._cfg is None else getattr(self._cfg, "name", None),
                "out_dir": None if self._out_dir is None else str(self._out_dir),
                "trainer_state": control_status.get("state"),
                "progress": float(control_status.get("progress", 0.0) or 0.0),
                "env_steps": int(control_status.get("env_steps", 0) or 0),
                "updates": updates,
                "param_rounds": self._param_rounds,
                "elapsed_s": 0.0 if self._started_at is None else end - self._started_at,
                "metrics": {k: _plain(v) for k, v in dict(latest).items()},
                "history": list(self._history),
            }

    # -- the trainer thread ----------------------------------------------------------------
    def _run(self, train_fn: Callable[..., Any], config, out_dir: Path, control, resume: bool,
             train_kwargs: dict) -> None:
        with contextlib.suppress(OSError, AttributeError):
            # Linux: a thread id works as a process id here, so this lowers only the trainer
            # (and threads it starts), never the actor or the server.
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), _TRAINER_NICE)
        try:
            train_fn(
                config,
                out_dir,
                control=control,
                on_metrics=self._on_metrics,
                on_params=self._on_params,
                resume=resume,
                **train_kwargs,
            )
            final, error = ("stopped" if control.stopped else "finished"), None
        except Exception as e:  # reported through status(); the session keeps working
            final, error = "failed", f"{type(e).__name__}: {e}"
        with self._lock:
            self._state = final
            self._error = error
            self._ended_at = time.time()
        self._on_event()

    def _demonstrations(self) -> bool:
        # a fresh run with a warm start collects frontier demonstrations before its first update
        return not self._resume and int(getattr(self._cfg, "warm_start_steps", 0) or 0) > 0

    def _on_metrics(self, metrics: dict) -> None:
        record = {k: _plain(v) for k, v in dict(metrics).items()}
        with self._lock:
            if record.get("kind") == "update" and self._first_update_at is None:
                self._first_update_at = time.time()
            self._history.append(record)
            del self._history[:-_HISTORY_CAP]
        self._on_event()
        self._yield()

    def _on_params(self, params: Any) -> None:
        with self._lock:
            self._param_rounds += 1
        self._on_params_cb(params, self._cfg)
        self._yield()


def phase(state: str, updated: bool) -> str:
    """What a run is doing: "compiling" while it runs and its first update has not finished
    (XLA compiles the update then, and the warm start's demonstrations come first), else its
    state (idle, running, paused, finished, stopped, failed)."""
    return "compiling" if state == "running" and not updated else state


def _nts_run(config: str | dict, goals: int) -> tuple[Callable[..., Any], Any]:
    """(`lab.nts.train`, the validated `NTSConfig` for the session's G)."""
    try:
        from lab import nts
    except ImportError as e:
        raise SessionError(
            f"training needs the NTS agent (lab.nts), which is not available: {e}"
        ) from e
    # looked up now, not imported by name: tests replace lab.nts.train
    return nts.train, _resolve_config(nts, config, goals)


def _ans_run(config: dict | None, goals: int, fields: dict) -> tuple[Callable[..., Any], Any]:
    """(the ANS trainer, the validated `ANSConfig`: the shipped recipe, the session's G, then
    ``config`` and ``fields``); a bad one fails before the thread starts."""
    if isinstance(config, str):
        raise SessionError(
            f"ANS has no training presets ({shown(config)}): give a dict of its settings or None"
        )
    try:
        from lab.baselines.ans import trainer
        from lab.baselines.ans.config import config_from_dict
    except ImportError as e:
        raise SessionError(f"training needs the ANS baseline, which is not available: {e}") from e
    try:
        cfg = config_from_dict({"goals": goals, **(config or {}), **fields})
    except Exception as e:
        raise SessionError(f"bad ANS training config {shown(config)}: {e}") from e
    if cfg.goals != goals:
        raise SessionError(
            f"training config has G={cfg.goals} goal cells but the session uses G={goals}"
        )
    return trainer.train, cfg


def _ans_estimator(cfg: Any) -> dict:
    """The ANS trainer's ``pose_estimator`` argument: under noise with the learned estimator,
    lab.nts's (built now, so that a missing network fails before the thread starts)."""
    if not (cfg.noise and cfg.pose_estimator == "learned"):
        return {}
    try:
        from lab.nts.envs import env_pose_estimator

        return {"pose_estimator": env_pose_estimator("learned")}
    except Exception as e:
        raise SessionError(f"ANS under noise needs the learned pose estimator: {e}") from e


def _resolve_config(nts, config, goals: int):
    """The validated `NTSConfig` for the session's G; a bad config fails before the thread
    starts."""
    try:
        cfg = nts.make_config(config)
        if isinstance(config, str) or "goals" not in config:
            cfg = nts.make_config(cfg, goals=goals)
    except Exception as e:
        raise SessionError(f"bad training config {config!r}: {e}") from e
    if cfg.goals != goals:
        raise SessionError(
            f"training config has G={cfg.goals} goal cells but the session uses G={goals}"
        )
    return cfg


def _yielding_control(base: type, yield_fn: Callable[[], None]):
    """An instance of `lab.agent.TrainControl` whose pause points also yield to the actor."""

    class YieldingControl(base):  # type: ignore[misc, valid-type]
        def wait_if_paused(self, *args, **kwargs):
            result = super().wait_if_paused(*args, **kwargs)
            yield_fn()
            return result

    return YieldingControl()
