"""A race: two agents explore the same scene from the same seed, each in its own env.

Lockstep ``mode``: "decision" (every tick, each unfinished lane takes one decision) or "step"
(each tick, the lane behind in env steps decides, both when level), so the two robots have
driven about as far as each other whatever their decisions' lengths. Each lane's coverage is
its own. `verdict()` names the winner by coverage at the end, ties broken by ``auc_ratio``
(the coverage ratio averaged over the curve).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lab.limits import MAX_RACE_TICKS
from lab.session.agents import agent_name, check_agent, frame_size, nts_agent_from_checkpoint
from lab.session.episode import Episode, take_decision
from lab.session.errors import SessionError
from lab.session.recording import Recorder
from lab.session.runner import Runner
from lab.session.validators import as_count, as_name, as_seed, as_speed
from lab.session.views import episode_view

log = logging.getLogger(__name__)

RACE_AGENTS = ("nts10", "nts4", "frontier", "random")
MODES = ("decision", "step")


def race_agent(spec: Any, seed: int = 0) -> Any:
    """ "nts10", "nts4", "frontier", "random", a checkpoint path, or an agent object."""
    if not isinstance(spec, (str, Path)):
        return check_agent(spec)
    spec = as_name(spec, "race agent")
    key = str(spec).strip().lower()
    if key in ("frontier", "random"):
        from lab.baselines import FrontierAgent, RandomAgent

        return (FrontierAgent if key == "frontier" else RandomAgent)(goals=10, seed=seed)
    if key in ("nts10", "nts4", "nts-10", "nts-4"):
        try:
            from lab.nts import make_agent
        except ImportError as e:
            raise SessionError(f"agent {spec!r}: lab.nts is not available ({e})") from e
        try:
            return make_agent(goals=int(key.replace("nts", "").strip("-")))
        except Exception as e:
            raise SessionError(f"agent {spec!r}: no usable shipped checkpoint ({e})") from e
    path = Path(spec)
    try:
        found = path.is_file()
    except OSError as e:  # a name the file system refuses to look up
        raise SessionError(f"race agent {str(spec)[:60]!r}: {e.strerror or e}") from None
    if found:
        return nts_agent_from_checkpoint(path, None)
    raise SessionError(
        f"unknown race agent {str(spec)!r}: use {', '.join(RACE_AGENTS)} or a checkpoint file"
    )


def auc_ratio(curve: np.ndarray, explorable_m2: float) -> float:
    """Mean of the coverage-ratio curve (``curve [n]`` in m^2); 0 for an empty curve."""
    curve = np.asarray(curve, np.float64)
    if curve.size == 0 or explorable_m2 <= 0:
        return 0.0
    return float(np.mean(curve / explorable_m2))


class Lane:
    """One racer: its agent, its own env and episode, optionally a recorder."""

    def __init__(
        self, label: str, agent: Any, scene: Any, seed: int, env_kwargs: dict, record: bool
    ):
        from lab.env import ExplorationEnv

        self.label = label
        self.agent = agent
        self.goals = _agent_goals(agent)
        kwargs = dict(env_kwargs)
        size = frame_size(agent)
        if size is not None:
            kwargs.setdefault("frame_size", size)
        try:
            env = ExplorationEnv(scenes=scene, goals=self.goals, **kwargs)
            obs, info = env.reset(seed=seed, options={"scene": scene})
        except Exception as e:
            raise SessionError(f"cannot start a race lane in {scene.name!r}: {e}") from e
        agent.reset(obs, info, seed=seed)
        self.episode = Episode(env=env, scene=scene, seed=seed, obs=obs, info=info)
        self.recorder = Recorder(self.view(), self.name) if record else None

    @property
    def name(self) -> str:
        return agent_name(self.agent)

    def step(self) -> None:
        take_decision(self.episode, self.agent, self.goals)
        if self.recorder is not None:
            self.recorder.add(self.view(), "decision")

    def view(self) -> dict:
        return {**episode_view(self.episode, self.goals), "agent": self.name, "label": self.label}

    def result(self) -> dict:
        ep = self.episode
        curve = np.asarray(ep.info.get("curve", []), np.float64)
        return {
            "name": self.name,
            "label": self.label,
            "coverage_m2": float(ep.info["coverage_m2"]),
            "coverage_ratio": float(ep.info["coverage_ratio"]),
            "auc_ratio": auc_ratio(curve, float(ep.scene.explorable_m2)),
            "curve": [float(v) for v in curve],
            "steps": ep.steps,
            "decisions": ep.decisions,
            "done": ep.done,
        }


class Race:
    """Two `Lane`s in lockstep. Thread-safe; listeners hear "race" after each change.

    Args:
      agents: two agent specs (see `race_agent`) or agent objects.
      scene: a `Scene`; seed: the episode seed of both lanes.
      mode: "decision" or "step" (see the module docstring).
      env_kwargs: extra `ExplorationEnv` arguments for both lanes.
      record: record each lane's episode (written when the race ends).
    """

    def __init__(
        self,
        agents: tuple[Any, Any] | list[Any],
        scene: Any,
        seed: int = 0,
        *,
        mode: str = "decision",
        env_kwargs: dict | None = None,
        record: bool = False,
        notify: Callable[[], None] | None = None,
    ):
        if not isinstance(agents, (list, tuple)) or len(agents) != 2:
            raise SessionError("a race needs exactly two agents")
        if mode not in MODES:
            raise SessionError(f"race mode must be one of {', '.join(MODES)}, got {mode!r}")
        seed = as_seed(seed)
        built = [race_agent(a, seed) for a in agents]
        if built[0] is built[1]:
            raise SessionError(
                "the two racers must be two agent objects (each keeps its own state)"
            )
        self.mode = mode
        self.scene = scene
        self.seed = seed
        self.lanes = [
            Lane(label, agent, scene, seed, dict(env_kwargs or {}), record)
            for label, agent in zip(("A", "B"), built)
        ]
        self.recordings: list[Path] = []
        self._lock = threading.RLock()
        self._notify = notify or (lambda: None)
        self._runner = Runner("lab-race", self._loop)
        self._speed = 2.0
        self._closed = False
        self.error: str | None = None

    @property
    def done(self) -> bool:
        return all(lane.episode.done for lane in self.lanes)

    @property
    def running(self) -> bool:
        return self._runner.running

    def step(self) -> list[str]:
        """One lockstep tick; returns the labels of the lanes that decided."""
        with self._lock:
            self._check_live()
            live = [lane for lane in self.lanes if not lane.episode.done]
            if self.mode == "step":
                behind = min(lane.episode.steps for lane in live)
                live = [lane for lane in live if lane.episode.steps == behind]
            for lane in live:
                lane.step()
            finished = self.done
        if finished:
            self._write_recordings()
        self._notify()
        return [lane.label for lane in live]

    def run_to_end(self, max_ticks: int = MAX_RACE_TICKS) -> dict:
        """Tick until both episodes end (at most `max_ticks` ticks); -> `verdict()`."""
        max_ticks = as_count(max_ticks, "max_ticks", MAX_RACE_TICKS)
        for _ in range(max_ticks):
            if self.done:
                break
            self.step()
        return self.verdict()

    def run(self, speed: float | None = None) -> None:
        """Tick in the background at ``speed`` ticks per second until paused or over."""
        with self._lock:
            if speed is not None:
                self._speed = as_speed(speed)
            self._check_live()
            if self.running:
                return
            self.error = None
            self._runner.start()
        self._notify()

    def pause(self, timeout: float = 30.0) -> None:
        self._runner.stop(timeout)
        self._notify()

    def _check_live(self) -> None:
        if self._closed:
            raise SessionError("this race has ended: start another")
        if self.done:
            raise SessionError("the race is over: start another")

    def _loop(self, stop: threading.Event) -> None:
        while not stop.is_set() and not self.done:
            t0 = time.monotonic()
            try:
                self.step()
            except Exception as e:  # shown on the page; the loop stops
                if isinstance(e, SessionError) and (self._closed or self.done):
                    break  # closed or finished by another caller since the check: no error
                log.exception("race step failed")
                self.error = f"{type(e).__name__}: {e}"
                break
            stop.wait(max(0.0, 1.0 / self._speed - (time.monotonic() - t0)))
        self._notify()

    def snapshot(self) -> dict:
        """``{"mode", "seed", "scene", "done", "running", "error", "lanes": [view, view],
        "verdict": verdict() or None}``; each view is an `episode_view` plus agent, label."""
        with self._lock:
            return {
                "mode": self.mode,
                "seed": self.seed,
                "scene": self.scene.name,
                "done": self.done,
                "running": self.running,
                "error": self.error,
                "lanes": [lane.view() for lane in self.lanes],
                "verdict": self.verdict() if self.done else None,
            }

    def verdict(self) -> dict:
        """``{"agents": [result, result], "winner": name or "tie", "text"}``; a result holds
        name, label, coverage_m2, coverage_ratio, auc_ratio, curve, steps, decisions, done."""
        with self._lock:
            res = [lane.result() for lane in self.lanes]
        keys = [(r["coverage_ratio"], r["auc_ratio"]) for r in res]
        if keys[0] == keys[1]:
            winner = "tie"
        else:
            w = res[0] if keys[0] > keys[1] else res[1]
            winner = (
                w["name"] if res[0]["name"] != res[1]["name"] else f"{w['name']} ({w['label']})"
            )
        parts = [
            f"{r['label']} {r['name']}: {100 * r['coverage_ratio']:.1f} % at step {r['steps']}, "
            f"auc_ratio {r['auc_ratio']:.3f}"
            for r in res
        ]
        text = "; ".join(parts) + (" — a tie" if winner == "tie" else f" — {winner} wins")
        return {"agents": res, "winner": winner, "text": text}

    def _write_recordings(self) -> None:
        for lane in self.lanes:
            rec, lane.recorder = lane.recorder, None
            if rec is not None:
                try:
                    self.recordings.append(rec.save())
                except Exception:
                    log.exception("cannot write a race recording")

    def close(self) -> None:
        """Stop the loop and release both lanes' envs (the lanes whatever the stop does);
        a closed race neither steps nor runs again."""
        with self._lock:
            self._closed = True
        try:
            self.pause()
        finally:
            with self._lock:
                for lane in self.lanes:
                    lane.episode.close()


def _agent_goals(agent: Any) -> int:
    # Every lab agent (random, frontier, NTS) knows its G; an outside agent acts on G = 10.
    return int(getattr(agent, "goals", 10))
