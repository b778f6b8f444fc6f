"""`Session`: the one thread-safe object that the server, the tests and scripts drive.

It owns an `ExplorationEnv` episode and an agent, and exposes decisions, hand-picked goals,
teleoperation, a background run loop, background training, checkpoints and scene uploads.
Every public method validates before it mutates: a refused call raises `SessionError` and
leaves the session exactly as it was. One re-entrant lock serialises all state changes;
listeners (the server) are told after the lock is released.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lab.session.agents import (
    Decoding,
    agent_name,
    check_agent,
    default_agent,
    frame_size,
)
from lab.session.checkpoints import AgentParameters
from lab.session.episode import Episode, take_decision
from lab.session.errors import SessionError
from lab.session.goto import Target, follow
from lab.session.recording import Recorder
from lab.session.replay import Replay
from lab.session.replaying import RecordAndReplay
from lab.session.runner import Runner
from lab.session.scene_library import SceneLibrary
from lab.session.training import Training
from lab.session.uploads import DEFAULT_MAX_UPLOAD_BYTES, Uploads, sanitize_filename
from lab.session.validators import (
    MAX_SPEED,
    MOTION_NAMES,
    as_float,
    as_goal,
    as_goals,
    as_motion,
    as_node,
    as_seed,
    as_speed,
)
from lab.session.views import as_pose, episode_view

__all__ = ["DEFAULT_MAX_UPLOAD_BYTES", "MAX_SPEED", "MOTION_NAMES", "Session", "sanitize_filename"]

log = logging.getLogger(__name__)

RATE_WINDOW = 10  # decisions the shown decision rate is measured over

Listener = Callable[[str], None]


class Session(RecordAndReplay, AgentParameters, SceneLibrary):
    """A live exploration episode with an agent, shared by every caller.

    Args:
      scene: scene name, path or `Scene` (default `lab.scenes.DEFAULT_SCENE`).
      agent: any `ExplorationAgent`; default: the shipped NTS agent (``checkpoint`` or the
        one in lab/assets/checkpoints), falling back to the frontier baseline.
      checkpoint: NTS checkpoint for the default agent.
      goals: G, the goal grid is G x G.
      seed: episode seed of the first reset.
      env_kwargs: extra `ExplorationEnv` arguments (frame_size, map_size, noise, ...).
      max_upload_bytes: uploads larger than this are refused.
      train_dir: where background training runs write (default LAB_HOME/training).
      record: record every episode to LAB_HOME/recordings (the page turns this on).
    """

    def __init__(
        self,
        scene: Any = None,
        *,
        agent: Any = None,
        checkpoint: str | Path | None = None,
        goals: int = 10,
        seed: int = 0,
        env_kwargs: dict | None = None,
        max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
        train_dir: str | Path | None = None,
        record: bool = False,
    ):
        self._lock = threading.RLock()
        self.goals = as_goals(goals)
        self._env_kwargs = dict(env_kwargs or {})
        self._train_dir = None if train_dir is None else Path(train_dir)
        self._listeners: list[Listener] = []
        self.uploads = Uploads(max_upload_bytes)
        # where the acting agent's parameters come from: a checkpoint's file name, training,
        # or "" (the agent as built: the shipped checkpoint or the object given)
        self.agent_from = Path(checkpoint).name if agent is None and checkpoint else ""
        if agent is None:
            agent, note = default_agent(self.goals, checkpoint)
        else:
            note = ""
        self._agent = check_agent(agent)
        self.agent_note = note
        # Render the frames the agent was trained on (e.g. 256 px for the paper config).
        size = frame_size(agent)
        if size is not None:
            self._env_kwargs.setdefault("frame_size", size)
        self._pending_params: Any = None
        self._version = 0
        self._closed = False
        # The run loop.
        self._runner = Runner("lab-run", self._run_loop, on_exit=lambda: self._notify("run"))
        self._speed = 2.0
        self._run_error: str | None = None
        self._auto_next = False  # the run loop starts the next episode when one ends
        self._decided_at: collections.deque[float] = collections.deque(maxlen=RATE_WINDOW)
        # "go there": the hand-picked goal kept over decisions, and what became of the last one
        self._target: Target | None = None
        self._target_note = ""
        self.train = Training(
            self._receive_params, lambda: self._notify("train"), self._default_train_dir, self.goals
        )
        self._episode: Episode | None = None
        self._record = bool(record)
        self._recorder: Recorder | None = None
        self.last_recording: Path | None = None  # the file of the last episode recorded
        self._replay: Replay | None = None
        self._race: Any = None  # lab.session.race.Race
        from lab.scenes import DEFAULT_SCENE

        self.reset(scene=DEFAULT_SCENE if scene is None else scene, seed=seed)

    # -- listeners -------------------------------------------------------------------------
    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Call ``listener(kind)`` after every change; returns an unsubscribe function.

        ``kind`` is one of "reset", "step", "teleop", "run", "train", "scenes", "agent",
        "recording" (an episode was written), "replay" (replay opened, moved or closed),
        "race".
        Listeners run in the thread that made the change, after the session lock is released.
        """
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def _notify(self, kind: str) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(kind)
            except Exception:  # a broken view must not break the session
                log.exception("session listener failed on %r", kind)

    # -- episode ---------------------------------------------------------------------------
    @property
    def agent(self) -> Any:
        return self._agent

    @property
    def max_upload_bytes(self) -> int:
        return self.uploads.max_bytes

    @max_upload_bytes.setter
    def max_upload_bytes(self, value: int) -> None:
        self.uploads.max_bytes = int(value)

    @property
    def max_steps(self) -> int:
        """Low-level steps per episode (the env's ``max_steps``)."""
        return int(self._episode.env.unwrapped.max_steps)

    @property
    def local_steps(self) -> int:
        """Low-level steps per decision at most (the env's ``local_steps``; the curve's spacing)."""
        return int(self._episode.env.unwrapped.local_steps)

    @property
    def scene(self) -> Any:
        """The `Scene` of the current episode."""
        return self._episode.scene

    @property
    def version(self) -> int:
        """Increases with every change of the episode (a cheap "has anything moved?")."""
        return self._version

    @property
    def running(self) -> bool:
        return self._runner.running

    def priority(self):
        """Context manager for work the user is waiting on (a view pushing a step): while
        it is held, background training waits at its next pause point."""
        return self.train.yield_to_actor()

    def reset(self, scene: Any = None, seed: int | None = None) -> dict:
        """Start a new episode (same scene and next seed by default); returns `summary()`."""
        self.pause()
        return self._new_episode(scene, seed)

    def _new_episode(self, scene: Any, seed: int | None) -> dict:
        # `reset` without stopping the run loop: the loop itself calls this between episodes
        with self._lock:
            self._check_open()
            ep = self._episode
            if scene is None:
                if ep is None:
                    raise SessionError("no scene given")
                scene_obj = ep.scene
            else:
                scene_obj = self._resolve_scene(scene)
            seed = as_seed((0 if ep is None else ep.seed + 1) if seed is None else seed)
            # A fresh env per episode: if building it fails, the old episode is untouched.
            try:
                env = self._make_env(scene_obj)
                obs, info = env.reset(seed=seed, options={"scene": scene_obj})
            except SessionError:
                raise
            except Exception as e:
                raise SessionError(
                    f"cannot start an episode in scene {scene_obj.name!r}: {e}"
                ) from e
            self._agent.reset(obs, info, seed=seed)
            old = self._episode
            self._episode = Episode(env=env, scene=scene_obj, seed=seed, obs=obs, info=info)
            self._run_error = None
            self._target, self._target_note = None, ""
            self._decided_at.clear()
            self._version += 1
            if old is not None:
                old.close()
            finished, self._recorder = self._recorder, None
            if self._record:
                self._recorder = Recorder(episode_view(self._episode, self.goals), self.agent_name)
            summary = self.summary()
        self._write_recording(finished)
        self._notify("reset")
        return summary

    def _check_live(self) -> None:
        self._check_open()
        if self._replay is not None:
            raise SessionError("a recording is being replayed: return to live first")

    def step(self, goal: int | None = None) -> dict:
        """One decision: the agent searches, then the robot drives (up to `local_steps`).

        With ``goal`` (a goal cell in [0, G*G)) the robot goes there instead; the agent's
        own choice, weights and tree are still computed and kept for comparison. Without one,
        a goal set by `go_to` is driven to (and kept until it is reached or given up).
        Returns a small summary: action, agent_action, hand_picked, reward, coverage, done,
        and the time the agent (act_ms) and the env (env_ms) took.
        """
        with self._lock:
            self._check_live()
            ep = self._episode
            if ep.done:
                raise SessionError("the episode is over: reset to start another")
            if goal is not None:
                goal = as_goal(goal, self.goals)
            target = self._target if goal is None else None
            self._apply_pending_params()
            with self.train.yield_to_actor():
                result = take_decision(ep, self._agent, self.goals,
                                       goal if target is None else target.goal)
            if target is not None:
                self._target, self._target_note = follow(target, ep.info.get("end_reason"))
            self._decided_at.append(time.monotonic())
            self._version += 1
            finished = self._record_frame("decision")
        self._write_recording(finished)
        self._notify("step")
        return result

    def teleop(self, action: int | str) -> dict:
        """One low-level motion: 0/"left"/"a", 1/"right"/"d", 2/"forward"/"w"."""
        with self._lock:
            self._check_live()
            ep = self._episode
            if ep.done:
                raise SessionError("the episode is over: reset to start another")
            motion = as_motion(action)
            obs, reward, terminated, truncated, info = ep.env.unwrapped.step_motion(motion)
            ep.advance(obs, info, reward, terminated or truncated)
            self._version += 1
            result = {
                "motion": MOTION_NAMES[motion],
                "reward": float(reward),
                "coverage_m2": float(info.get("coverage_m2", 0.0)),
                "coverage_ratio": float(info.get("coverage_ratio", 0.0)),
                "done": ep.done,
            }
            finished = self._record_frame("teleop")
        self._write_recording(finished)
        self._notify("teleop")
        return result

    def go_to(self, goal: int | None) -> dict:
        """"Go there": drive to goal cell ``goal`` at every decision (Step or Run) until it is
        reached or given up (`lab.session.goto`); None abandons it. -> `summary()`."""
        with self._lock:
            self._check_live()
            if goal is None:
                if self._target is not None:
                    self._target_note = f"abandoned goal {self._target.goal}"
                self._target = None
            else:
                if self._episode.done:
                    raise SessionError("the episode is over: reset to start another")
                self._target = Target(as_goal(goal, self.goals))
                self._target_note = f"going to goal {self._target.goal}"
            self._version += 1
            summary = self.summary()
        self._notify("step")
        return summary

    def set_auto_next(self, on: bool) -> None:
        """When on, the run loop starts the next episode (next seed) as soon as one ends."""
        self._auto_next = bool(on)

    @property
    def auto_next(self) -> bool:
        return self._auto_next

    # -- the run loop ----------------------------------------------------------------------
    def run(self, speed: float | None = None) -> None:
        """Step in the background at ``speed`` decisions per second until paused or done."""
        with self._lock:
            self._check_live()
            if speed is not None:
                self._speed = as_speed(speed)
            if self._episode.done:
                raise SessionError("the episode is over: reset to start another")
            if self.running:
                return
            self._run_error = None
            self._decided_at.clear()  # the rate shown is the run's, not the pauses' before it
            self._runner.start()
        self._notify("run")

    def set_speed(self, speed: float) -> None:
        self._speed = as_speed(speed)

    def pause(self, timeout: float = 30.0) -> None:
        """Stop the run loop (waits for the decision in progress); no-op when not running."""
        self._runner.stop(timeout)

    def _run_loop(self, stop: threading.Event) -> None:
        while not stop.is_set():
            t0 = time.monotonic()
            try:
                self.step()
            except SessionError as e:
                if not self._episode.done:
                    self._run_error = str(e)
                break
            except Exception as e:  # shown on the page; the loop stops, the session lives
                log.exception("run loop step failed")
                self._run_error = f"{type(e).__name__}: {e}"
                break
            if self._episode.done:
                if not self._auto_next or stop.is_set():
                    break
                try:
                    self._new_episode(None, None)
                except SessionError as e:
                    self._run_error = str(e)
                    break
            stop.wait(max(0.0, 1.0 / self._speed - (time.monotonic() - t0)))
        # the runner tells the listeners ("run") once this loop no longer counts as running

    # -- race ------------------------------------------------------------------------------
    @property
    def race(self) -> Any:
        """The current `lab.session.race.Race`, or None."""
        return self._race

    def start_race(
        self, agents: Any, scene: Any = None, seed: int | None = None, mode: str = "decision"
    ) -> Any:
        """A new `Race` of two agents on ``scene`` (default: this episode's) and ``seed``
        (default: this episode's); the live run loop and any earlier race stop. Race
        episodes are recorded when this session records."""
        from lab.session.race import Race

        with self._lock:
            self._check_open()
            scene_obj = self._episode.scene if scene is None else self._resolve_scene(scene)
            seed = self._episode.seed if seed is None else seed
            race = Race(
                agents, scene_obj, seed, mode=mode, env_kwargs=self._env_kwargs,
                record=self._record, notify=lambda: self._notify("race"),
            )  # fmt: skip
        self.pause()
        self.stop_race()
        with self._lock:  # a race another caller started meanwhile is replaced, not leaked
            replaced, self._race = self._race, race
        if replaced is not None:
            replaced.close()
        self._notify("race")
        return race

    def stop_race(self) -> None:
        """Stop and drop the current race (no-op without one); its lanes are closed whatever
        happens while it stops."""
        with self._lock:
            race, self._race = self._race, None
        if race is not None:
            try:
                race.close()
            finally:
                self._notify("race")

    # -- views -----------------------------------------------------------------------------
    @property
    def agent_name(self) -> str:
        return agent_name(self._agent)

    def summary(self) -> dict:
        """Small plain dict: scene, seed, decisions, steps, done, coverage, agent (its name),
        agent_from (the checkpoint file or training its parameters come from; "" as built),
        running, speed, decision_rate (decisions/s over the last few, None before two),
        auto_next, target (the "go there" goal or None) and target_note, run_error."""
        with self._lock:
            ep = self._episode
            info = ep.info
            return {
                "scene": ep.scene.name,
                "seed": ep.seed,
                "decisions": ep.decisions,
                "steps": int(info.get("steps", 0)),
                "done": ep.done,
                "coverage_m2": float(info.get("coverage_m2", 0.0)),
                "coverage_ratio": float(info.get("coverage_ratio", 0.0)),
                "agent": self.agent_name,
                "agent_from": self.agent_from,
                "agent_note": self.agent_note,
                "running": self.running,
                "speed": self._speed,
                "decision_rate": decision_rate(list(self._decided_at)),
                "auto_next": self._auto_next,
                "target": None if self._target is None else self._target.goal,
                "target_note": self._target_note,
                "run_error": self._run_error,
                "version": self._version,
            }

    def snapshot(self) -> dict:
        """Everything a view needs, as plain numpy arrays and Python numbers (copies).

        Keys (M = map cells of the square map frame, H x W = the scene grid, G = goals):
          scene, scene_origin (x, y), resolution, seed, decisions, steps, done, version,
          agent, agent_from, agent_note, running, speed, run_error, goals (G),
          pose [3] (true), sensor_pose [3], trajectory [T, 3] (true poses so far),
          rgb [S, S, 3] uint8, depth [S, S] float32 (metres),
          obs_map [3, M, M] uint8 (the agent's obstacle, explored, visited channels),
          map_frame (x0, y0, side_m),
          gt_obstacle, gt_explorable, map_obstacle, map_explored, map_visited [H, W] bool,
          predicted_map [2, M, M] float32 in [0, 1] or None, predicted_pose [3] or None,
          coverage_m2, coverage_ratio, explorable_m2, curve [n] (m^2 every 25 steps),
          goal_cell (int or None), goal_xy [2] or None, planned_path [n, 2], last_path [n, 3],
          agent_action, hand_picked, reward, value, weights [G*G] or None,
          valid_goals [G*G] bool or None,
          tree: {parent, action, visits, value, q, prior, reward, depth: [N]} or None,
          train: `Training.status()` without its history.
        """
        with self._lock:
            if self._replay is None:
                snap = {**self.summary(), **episode_view(self._episode, self.goals), "replay": None}
            else:
                view = self._replay.view()
                status = self._replay.status()
                snap = {
                    **self.summary(),
                    **view,
                    "agent": status["agent"],
                    "agent_from": "",
                    "agent_note": "",
                    "replay": status,
                }
        train = self.train.status()
        train.pop("history", None)
        snap["train"] = train
        return snap

    def decode(self, node: int) -> dict:
        """The map ``[2, M, M]`` (obstacle, explored) and pose ``[3]`` that a node of the last
        tree imagines."""
        with self._lock:
            ep = self._episode
            last = ep.last
            tree = None if last is None else last.decision.tree
            if tree is None:
                raise SessionError(
                    "no search tree yet: take a step with an agent that searches (NTS)"
                )
            if self._replay is not None:
                raise SessionError(
                    "a replayed tree cannot be decoded (no hidden states are recorded)"
                )
            if not isinstance(self._agent, Decoding):
                raise SessionError(f"agent {self.agent_name!r} cannot decode tree nodes")
            node = as_node(node, int(np.asarray(tree.parent).shape[0]))
            out = self._agent.decode(node)
            return {
                "node": node,
                "map": np.array(out["map"], np.float32),
                "pose": as_pose(out["pose"]),
            }

    # -- geometry helpers for views --------------------------------------------------------
    def goal_of_xy(self, x: float, y: float) -> int:
        """The goal cell that contains the metric point (x, y); SessionError outside the map
        frame."""
        with self._lock:
            x, y = as_float(x, "x"), as_float(y, "y")
            x0, y0, side = (float(v) for v in self._episode.info["map_frame"])
            if not (x0 <= x < x0 + side and y0 <= y < y0 + side):
                raise SessionError(f"({x:.2f}, {y:.2f}) m is outside the map")
            cell = side / self.goals
            col = min(int((x - x0) / cell), self.goals - 1)
            row = min(int((y - y0) / cell), self.goals - 1)
            return row * self.goals + col

    def cell_center(self, cell: int) -> tuple[float, float]:
        with self._lock:
            cell = as_goal(cell, self.goals)
            x0, y0, side = (float(v) for v in self._episode.info["map_frame"])
            size = side / self.goals
            row, col = divmod(cell, self.goals)
            return x0 + (col + 0.5) * size, y0 + (row + 0.5) * size

    def _default_train_dir(self) -> Path:
        from lab.paths import lab_home

        base = self._train_dir or (lab_home() / "training")
        return base / time.strftime("run-%Y%m%d-%H%M%S")

    def _make_env(self, scene):
        from lab.env import ExplorationEnv

        return ExplorationEnv(scenes=scene, goals=self.goals, **self._env_kwargs)

    # -- misc ------------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise SessionError("the session is closed")

    def close(self) -> None:
        """Stop the run loop, a race and training, write a recording in progress, release the
        env. Idempotent."""
        self.pause()
        self.stop_race()
        if self.train.active:
            try:
                self.train.stop()
            except SessionError:
                pass
        with self._lock:
            if self._closed:
                return
            self._closed = True
            finished, self._recorder = self._recorder, None
            if self._episode is not None:
                self._episode.close()
        self._write_recording(finished)

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def decision_rate(times: list[float]) -> float | None:
    """Decisions per second from their ``times`` (monotonic seconds, oldest first): the
    intervals' mean rate; None with fewer than two."""
    if len(times) < 2 or times[-1] <= times[0]:
        return None
    return (len(times) - 1) / (times[-1] - times[0])
