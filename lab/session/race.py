"""A race: two agents explore the same scene from the same seed, each in its own env.

Lockstep ``mode``: "decision" (every tick, each unfinished lane takes one decision) or "step"
(each tick, the lane behind in env steps decides, both when level), so the two robots have
driven about as far as each other whatever their decisions' lengths. Each lane's coverage is
its own. `verdict()` judges the two on three counts: the coverage ratio at the episode's end
(step 1000), at its middle (step 500) and ``auc_ratio`` (the coverage ratio averaged over the
curve: how early the area was seen). Each count names its winner, or a tie when the two are
within `TIE_EPS`; the race's winner is the agent that wins more counts (`judge`).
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
from lab.session.validators import as_count, as_name, as_seed, as_speed, shown_path
from lab.session.views import episode_view
from lab.sim import CURVE_EVERY

log = logging.getLogger(__name__)

RACE_AGENTS = ("nts10", "nts4", "ans", "utility", "frontier", "random")
MODES = ("decision", "step")
# Ratios (coverage and auc_ratio, both in [0, 1]) closer than this are a tie: half a
# percentage point is less floor than one goal cell holds in the bundled flats.
TIE_EPS = 0.005
# (key of a lane result, how the verdict names it); the middle step is the result's mid_step.
COUNTS = (("coverage_ratio", "end"), ("mid_coverage_ratio", "mid"), ("auc_ratio", "auc_ratio"))


def race_agent(spec: Any, seed: int = 0) -> Any:
    """ "nts10", "nts4", "ans", "utility", "frontier", "random", a checkpoint path (NTS or
    ANS), or an agent object."""
    if not isinstance(spec, (str, Path)):
        return check_agent(spec)
    spec = as_name(spec, "race agent")
    key = str(spec).strip().lower()
    if key in ("utility", "frontier", "random"):
        from lab.baselines import FrontierAgent, RandomAgent, UtilityFrontierAgent

        cls = {"utility": UtilityFrontierAgent, "frontier": FrontierAgent,
               "random": RandomAgent}[key]
        return cls(goals=10, seed=seed)
    if key in ("nts10", "nts4", "nts-10", "nts-4"):
        try:
            from lab.nts import make_agent
        except ImportError as e:
            raise SessionError(f"agent {spec!r}: lab.nts is not available ({e})") from e
        try:
            return make_agent(goals=int(key.replace("nts", "").strip("-")))
        except Exception as e:
            raise SessionError(f"agent {spec!r}: no usable shipped checkpoint ({e})") from e
    if key == "ans":
        return _ans_agent(None, spec)
    path = Path(spec)
    try:
        found = path.is_file()
    except OSError as e:  # a name the file system refuses to look up
        raise SessionError(f"race agent {shown_path(spec, 60)}: {e.strerror or e}") from None
    if found:
        from lab.baselines.ans.checkpoint import is_ans_checkpoint

        if is_ans_checkpoint(path):
            return _ans_agent(path, spec)
        return nts_agent_from_checkpoint(path, None)
    raise SessionError(
        f"unknown race agent {str(spec)!r}: use {', '.join(RACE_AGENTS)} or a checkpoint file"
    )


def _ans_agent(path: Path | None, spec: Any) -> Any:
    """ANS's global policy from `path` (None: the shipped ans.ckpt); SessionError if not."""
    from lab.baselines.ans import ANSCheckpointError
    from lab.baselines.ans.agent import ANSAgent

    try:
        return ANSAgent(checkpoint=path)
    except ANSCheckpointError as e:
        raise SessionError(f"agent {str(spec)[:60]!r}: {e}") from None


def coverage_at(curve: np.ndarray, explorable_m2: float, step: int, every: int) -> float:
    """The coverage ratio at ``step`` from ``curve [n]`` (m^2 after every ``every`` steps:
    sample k is step (k + 1) * every): the last sample at or before it; the final one past the
    curve's end, 0 before its first sample."""
    curve = np.asarray(curve, np.float64)
    k = min(int(step) // int(every), curve.shape[0])
    if k < 1 or explorable_m2 <= 0:
        return 0.0
    return float(curve[k - 1] / explorable_m2)


def mid_step(max_steps: int, every: int) -> int:
    """The episode's middle on the curve's grid (500 for 1000 steps every 25)."""
    return max(int(every), int(max_steps) // 2 // int(every) * int(every))


def judge(results: list[dict], eps: float = TIE_EPS) -> dict:
    """Who wins each count of `COUNTS`, and the race. ``results``: two dicts with name,
    label and every count's key. -> ``{"winners": {count: name or "tie"}, "winner": name or
    "tie", "wins": [wins of A, wins of B]}``; names carry the label when both agents share
    one (``"frontier (A)"``)."""
    a, b = results
    same = a["name"] == b["name"]

    def named(r: dict) -> str:
        return f"{r['name']} ({r['label']})" if same else r["name"]

    winners, wins = {}, [0, 0]
    for key, count in COUNTS:
        diff = float(a[key]) - float(b[key])
        if abs(diff) <= eps:
            winners[count] = "tie"
            continue
        k = 0 if diff > 0 else 1
        wins[k] += 1
        winners[count] = named(results[k])
    winner = "tie" if wins[0] == wins[1] else named(results[0 if wins[0] > wins[1] else 1])
    return {"winners": winners, "winner": winner, "wins": wins}


def verdict_text(results: list[dict], judged: dict) -> str:
    """One line: each agent's three counts, each count's winner, the race's winner."""
    mid = results[0]["mid_step"]
    parts = [
        f"{r['label']} {r['name']}: {100 * r['coverage_ratio']:.1f} % at step {r['steps']}, "
        f"{100 * r['mid_coverage_ratio']:.1f} % at step {mid}, auc_ratio {r['auc_ratio']:.3f}"
        for r in results
    ]
    w = judged["winners"]
    counts = (f"at step {results[0]['steps']}: {w['end']} · at step {mid}: {w['mid']} · "
              f"auc_ratio: {w['auc_ratio']}")
    top = max(judged["wins"])
    final = "a tie" if judged["winner"] == "tie" else f"{judged['winner']} wins {top} of 3"
    return "; ".join(parts) + f" — {counts} — {final}"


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
        explorable = float(ep.scene.explorable_m2)
        mid = mid_step(ep.env.unwrapped.max_steps, CURVE_EVERY)
        return {
            "name": self.name,
            "label": self.label,
            "coverage_m2": float(ep.info["coverage_m2"]),
            "coverage_ratio": float(ep.info["coverage_ratio"]),
            "mid_step": mid,
            "mid_coverage_ratio": coverage_at(curve, explorable, mid, CURVE_EVERY),
            "auc_ratio": auc_ratio(curve, explorable),
            "curve": [float(v) for v in curve],
            "steps": ep.steps,
            "decisions": ep.decisions,
            "done": ep.done,
            **self._pose_errors(),
        }

    def _pose_errors(self) -> dict:
        """Under pose noise, the robot's pose error at the end and the raw odometry's (m)."""
        from lab.evaluation.evaluate import pose_errors

        info = self.episode.info
        if not info.get("pose_noise"):
            return {}
        own, odometry = pose_errors(info)
        return {"pose_error_m": own, "odometry_pose_error_m": odometry}


class Race:
    """Two `Lane`s in lockstep. Thread-safe; listeners hear "race" after each change.

    Args:
      agents: two agent specs (see `race_agent`) or agent objects.
      scene: a `Scene`; seed: the episode seed of both lanes.
      mode: "decision" or "step" (see the module docstring).
      env_kwargs: extra `ExplorationEnv` arguments for both lanes.
      lane_env_kwargs: per lane, arguments on top of ``env_kwargs`` (under pose noise, each
        agent's own pose estimator).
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
        lane_env_kwargs: tuple[dict, dict] | list[dict] | None = None,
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
        own = list(lane_env_kwargs or ({}, {}))
        if len(own) != 2:
            raise SessionError("lane_env_kwargs needs one dict per lane")
        self.lanes = [
            Lane(label, agent, scene, seed, {**(env_kwargs or {}), **extra}, record)
            for label, agent, extra in zip(("A", "B"), built, own)
        ]
        self.recordings: list[Path] = []
        self._lock = threading.RLock()
        self._notify = notify or (lambda: None)
        self._runner = Runner("lab-race", self._loop, on_exit=lambda: self._notify())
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
        """``{"agents": [result, result], "winners": {"end", "mid", "auc_ratio": name or
        "tie"}, "winner": name or "tie", "wins": [int, int], "text"}`` (see `judge`); a result
        holds name, label, coverage_m2, coverage_ratio (at the end), mid_step,
        mid_coverage_ratio, auc_ratio, curve, steps, decisions, done."""
        with self._lock:
            res = [lane.result() for lane in self.lanes]
        judged = judge(res)
        return {"agents": res, **judged, "text": verdict_text(res, judged)}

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
