"""`ExplorationEnv`: ANS's exploration task as a Gymnasium environment (a thin shell).

The work happens in `lab.sim.Simulator`; this class owns the episode bookkeeping, the spaces,
the scene choice and the seeding (``super().reset(seed=...)`` and ``self.np_random``).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lab.scenes.generator import SPLITS
from lab.scenes.scene import Scene
from lab.sim.camera import MAX_DEPTH
from lab.sim.coverage import REWARD_SCALE
from lab.sim.mapframe import MapFrame
from lab.sim.noise import NoiseModel
from lab.sim.simulator import NavResult, PoseEstimator, Simulator

SPLIT_NAMES = tuple(SPLITS)
MODES = ("goal", "motion")
_SCENE_CACHE_SIZE = 8
_POSE_LIMIT = 1e4  # metres; scenes are at most 50 m a side


class EnvError(ValueError):
    """Bad use of the exploration env (bad setting, action, option or call order)."""


class ExplorationEnv(gym.Env):
    """Explore an unseen scene; reward is 0.02 x new coverage (m^2).

    Args:
      scenes: a split name, e.g. "train" or "hard-val" (a random scene of that split each
        reset), a list of scene names / paths / `Scene` objects / split names (one drawn
        each reset; a split name drawn then draws a scene of its split), or one scene.
      goals: G, the goal grid is G x G over the square map frame (goal mode's actions).
      frame_size: RGB-D frame side in pixels.
      map_size: M, side of the observation's map channels.
      mode: "goal" (action = goal cell, up to `local_steps` planner steps) or "motion"
        (action = 0 left 10 deg, 1 right 10 deg, 2 forward 0.25 m).
      noise: ANS's actuation and pose-sensor noise (True, or a `NoiseModel`).
      pose_estimator: under noise, refine the odometry at every step, so that the robot's
        maps and plans use the refined pose: True for scan-to-map matching
        (`lab.sim.scanmatch`), "true" for the true pose (`lab.sim.simulator.TruePose`: not an
        estimator a robot has, the bound a perfect one gives), or a factory of any
        `lab.sim.simulator.PoseEstimator` (e.g. a learned frame-to-frame one,
        `lab.nts.pose_net.learned_estimator`).
      max_steps: low-level steps per episode (then truncated).
      local_steps: low-level steps per goal decision at most.
      render_mode: None or "rgb_array" (`render()` returns the current RGB frame).
      render_rgb_every_step: also render RGB at every low-level step of a decision and return
        the frames as ``info["frames"]`` (otherwise RGB is rendered once per observation).
      vector_info: give the info entries whose shape varies (``curve``, ``path``,
        ``planned_path``, ``goal_xy``, ``frames``) as Python lists, which gymnasium's vector
        envs can batch (they assume every array info has one shape); `make_vector_env` sets it.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenes: str | Scene | Sequence[str | Scene] = "train",
        goals: int = 10,
        frame_size: int = 128,
        map_size: int = 240,
        mode: str = "goal",
        noise: bool | NoiseModel = False,
        pose_estimator: bool | str | Callable[[], PoseEstimator] = False,
        max_steps: int = 1000,
        local_steps: int = 25,
        render_mode: str | None = None,
        render_rgb_every_step: bool = False,
        vector_info: bool = False,
    ):
        super().__init__()
        for name, v, lo in (
            ("goals", goals, 1),
            ("frame_size", frame_size, 8),
            ("map_size", map_size, 8),
            ("max_steps", max_steps, 1),
            ("local_steps", local_steps, 1),
        ):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
                raise EnvError(f"{name} must be an integer >= {lo}, got {v!r}")
        if frame_size % 2:
            raise EnvError(f"frame_size must be even, got {frame_size}")
        if mode not in MODES:
            raise EnvError(f"mode must be one of {MODES}, got {mode!r}")
        if render_mode not in (None, "rgb_array"):
            raise EnvError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.goals = int(goals)
        self.frame_size = int(frame_size)
        self.map_size = int(map_size)
        self.mode = mode
        self.noise_model = (
            noise if isinstance(noise, NoiseModel) else (NoiseModel() if noise else None)
        )
        if isinstance(pose_estimator, (bool, np.bool_)):
            pose_estimator = bool(pose_estimator)
        elif not (isinstance(pose_estimator, str) and pose_estimator == "true"
                  or callable(pose_estimator)):
            raise EnvError("pose_estimator must be True, False, \"true\" or a factory of pose "
                           f"estimators, got {pose_estimator!r}")
        self.pose_estimator = pose_estimator
        self.max_steps = int(max_steps)
        self.local_steps = int(local_steps)
        self.render_mode = render_mode
        self.render_rgb_every_step = bool(render_rgb_every_step)
        self.vector_info = bool(vector_info)
        self._scenes_spec = self._check_scenes(scenes)
        self._scene_cache: OrderedDict[Any, Scene] = OrderedDict()

        s, m = self.frame_size, self.map_size
        self.action_space = spaces.Discrete(self.goals * self.goals if mode == "goal" else 3)
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (s, s, 3), np.uint8),
                "depth": spaces.Box(0.0, MAX_DEPTH, (s, s, 1), np.float32),
                "pose": spaces.Box(
                    np.array([-_POSE_LIMIT, -_POSE_LIMIT, -np.pi], np.float32),
                    np.array([_POSE_LIMIT, _POSE_LIMIT, np.pi], np.float32),
                ),
                "map": spaces.Box(0, 1, (3, m, m), np.uint8),
            }
        )
        self.scene: Scene | None = None
        self.sim: Simulator | None = None
        self.frame: MapFrame | None = None
        self._done = True

    # -- scenes ------------------------------------------------------------------------------
    @staticmethod
    def _check_scenes(scenes):
        if isinstance(scenes, Scene):
            return ("fixed", scenes)
        if isinstance(scenes, str):
            if scenes in SPLIT_NAMES:
                return ("split", scenes)
            return ("fixed", scenes)
        if (
            isinstance(scenes, Sequence)
            and len(scenes) > 0
            and all(isinstance(s, (str, Scene)) for s in scenes)
        ):
            return ("list", list(scenes))
        raise EnvError(
            f"scenes must be a split name {SPLIT_NAMES}, a scene, a scene name or a "
            f"non-empty list of them, got {scenes!r}"
        )

    def _load(self, ref: str | Scene) -> Scene:
        if isinstance(ref, Scene):
            return ref
        if ref not in self._scene_cache:
            from lab.scenes import load_scene

            self._scene_cache[ref] = load_scene(ref)
            while len(self._scene_cache) > _SCENE_CACHE_SIZE:
                self._scene_cache.popitem(last=False)
        return self._scene_cache[ref]

    def _draw_scene(self) -> Scene:
        kind, spec = self._scenes_spec
        if kind == "fixed":
            return self._load(spec)
        if kind == "list":
            ref = spec[int(self.np_random.integers(len(spec)))]
            if not (isinstance(ref, str) and ref in SPLIT_NAMES):
                return self._load(ref)
            spec = ref  # a split name: one of its scenes, as for ("split", name)
        from lab.scenes import SPLITS, split_scene

        index = int(self.np_random.integers(len(SPLITS[spec])))
        key = (spec, index)
        if key not in self._scene_cache:
            self._scene_cache[key] = split_scene(spec, index)
            while len(self._scene_cache) > _SCENE_CACHE_SIZE:
                self._scene_cache.popitem(last=False)
        return self._scene_cache[key]

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"scene", "start_pose"}
        if unknown:
            raise EnvError(
                f"unknown reset options {sorted(unknown)}; expected 'scene', 'start_pose'"
            )
        scene = (
            self._load(options["scene"]) if options.get("scene") is not None else self._draw_scene()
        )
        if options.get("start_pose") is not None:
            sp = np.asarray(options["start_pose"], np.float64)
            if sp.shape != (3,) or not np.all(np.isfinite(sp)):
                raise EnvError(f"start_pose must be (x, y, heading), got {options['start_pose']!r}")
            start = tuple(float(v) for v in sp)
        else:
            start = tuple(
                float(v)
                for v in scene.start_poses[int(self.np_random.integers(len(scene.start_poses)))]
            )
        noise_rng = np.random.default_rng(int(self.np_random.integers(2**63)))
        sim = Simulator(
            scene, self.frame_size, self.noise_model, noise_rng, self.render_rgb_every_step,
            pose_estimator=self.pose_estimator,
        )
        try:
            sim.reset(start)
        except ValueError as e:
            raise EnvError(str(e)) from None
        self.scene, self.sim = scene, sim
        self.frame = MapFrame.of(scene, self.goals)
        self._done = False
        self._last_nav: NavResult | None = None
        p = np.asarray([sim.true_pose], np.float32)
        return self._obs(), self._info(
            path=p, goal_cell=-1, goal_xy=None, planned=np.zeros((0, 2), np.float32), reason="reset"
        )

    def step(self, action):
        if self.mode == "motion":
            return self.step_motion(action)
        return self.step_goal(action)

    def step_goal(self, action, obstacle_map: np.ndarray | None = None,
                  sensor_pose: np.ndarray | None = None):
        """One goal decision (usable in motion mode too).

        Args:
          action: goal cell in ``[0, G*G)``.
          obstacle_map: optional ``[H, W] bool`` obstacle map on the scene grid to plan this
            decision on (e.g. a predicted map, see `frame.to_grid`) instead of the robot's
            sensor map; obstacles seen during the decision are added to it.
          sensor_pose: optional (x, y, heading): the agent's corrected estimate of its pose
            (a pose estimator's output); the odometry, hence the robot's own map and plan,
            continue from it instead of the drifting sensor pose.
        """
        self._check_running()
        if not self._valid_int(action) or not 0 <= int(action) < self.goals * self.goals:
            raise EnvError(
                f"goal action must be an integer in [0, {self.goals * self.goals}), got {action!r}"
            )
        a = int(action)
        sim = self.sim
        if obstacle_map is not None:
            obstacle_map = np.asarray(obstacle_map)
            if obstacle_map.shape != self.scene.shape:
                raise EnvError(
                    f"obstacle_map has shape {obstacle_map.shape}, expected the scene "
                    f"grid's {self.scene.shape} (see frame.to_grid)"
                )
            obstacle_map = obstacle_map.astype(bool)
        if sensor_pose is not None:
            try:
                sp = np.asarray(sensor_pose, np.float64)
            except (TypeError, ValueError):
                sp = np.zeros(0)
            if (
                sp.shape != (3,)
                or not np.all(np.isfinite(sp))
                or np.any(np.abs(sp[:2]) > _POSE_LIMIT)
            ):
                raise EnvError(f"sensor_pose must be a finite (x, y, heading), got {sensor_pose!r}")
            th = (float(sp[2]) + np.pi) % (2 * np.pi) - np.pi
            sim.sensor_pose = (float(sp[0]), float(sp[1]), th)
        before = sim.coverage_m2
        target = self.frame.cell_center(a)
        nav = sim.navigate(
            target,
            self.frame.region(a),
            self.local_steps,
            self.max_steps,
            obstacle_map=obstacle_map,
        )
        self._last_nav = nav
        reward = REWARD_SCALE * (sim.coverage_m2 - before)
        truncated = sim.steps >= self.max_steps
        self._done = truncated
        info = self._info(
            path=nav.path,
            goal_cell=a,
            goal_xy=nav.goal_xy,
            planned=nav.planned_path,
            reason=nav.reason,
        )
        if nav.frames is not None:
            info["frames"] = list(nav.frames) if self.vector_info else nav.frames
        return self._obs(), float(reward), False, bool(truncated), info

    def step_motion(self, action):
        """One low-level motion (0 left, 1 right, 2 forward); usable in goal mode too."""
        self._check_running()
        if not self._valid_int(action) or int(action) not in (0, 1, 2):
            raise EnvError(
                f"motion action must be 0 (left), 1 (right) or 2 (forward), got {action!r}"
            )
        sim = self.sim
        before = sim.coverage_m2
        p0 = sim.true_pose
        sim.step_motion(int(action), rgb=True)
        reward = REWARD_SCALE * (sim.coverage_m2 - before)
        truncated = sim.steps >= self.max_steps
        self._done = truncated
        info = self._info(
            path=np.asarray([p0, sim.true_pose], np.float32),
            goal_cell=-1,
            goal_xy=None,
            planned=np.zeros((0, 2), np.float32),
            reason="motion",
        )
        return self._obs(), float(reward), False, bool(truncated), info

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        return self.sim.rgb()

    # -- helpers ------------------------------------------------------------------------------
    @staticmethod
    def _valid_int(a) -> bool:
        try:
            return int(a) == a and not isinstance(a, bool)
        except (TypeError, ValueError):
            return False

    def _check_running(self) -> None:
        if self.sim is None:
            raise EnvError("call reset() before step()")
        if self._done:
            raise EnvError("the episode is over (truncated); call reset()")

    def cell_center(self, action: int) -> tuple[float, float]:
        """Metric centre (x, y) of goal cell `action` (needs a reset scene)."""
        self._require_scene()
        return self.frame.cell_center(action)

    def goal_of_xy(self, x: float, y: float) -> int:
        """The goal cell holding metric (x, y), clamped into the map frame."""
        self._require_scene()
        return self.frame.goal_of_xy(x, y)

    def _require_scene(self) -> None:
        if self.frame is None:
            raise EnvError("no scene yet: call reset() first")

    def valid_goals(self) -> np.ndarray:
        """``[G*G] bool`` goal cells holding a cell reachable on the robot's own map."""
        sim = self.sim
        r, c = sim.planner.cell_of(*sim.sensor_pose[:2])
        comp = sim.planner.reachable_component(r, c)
        return self.frame.any_per_goal(comp)

    def _obs(self) -> dict[str, np.ndarray]:
        sim = self.sim
        maps = self.frame.resample(
            [sim.mapper.obstacle, sim.mapper.explored, sim.visited], self.map_size
        )
        return {
            "rgb": sim.rgb(),
            "depth": sim.depth()[:, :, None].astype(np.float32),
            "pose": np.asarray(sim.sensor_pose, np.float32),
            "map": maps,
        }

    def _info(self, path, goal_cell, goal_xy, planned, reason) -> dict[str, Any]:
        sim = self.sim
        info = {
            "pose": np.asarray(sim.true_pose, np.float32),
            "sensor_pose": np.asarray(sim.sensor_pose, np.float32),
            "coverage_m2": float(sim.coverage_m2),
            "coverage_ratio": float(sim.coverage_ratio),
            "steps": int(sim.steps),
            "curve": np.asarray(sim.curve, np.float32),
            "path": np.asarray(path, np.float32),
            "goal_cell": int(goal_cell),
            "goal_xy": np.asarray(goal_xy, np.float32) if goal_xy is not None else None,
            "planned_path": np.asarray(planned, np.float32),
            "gt_obstacle": sim.solid.copy(),
            "gt_explorable": sim.explorable.copy(),
            "map_obstacle": sim.mapper.obstacle.copy(),
            "map_explored": sim.mapper.explored.copy(),
            "map_visited": sim.visited.copy(),
            "map_collision": sim.planner.collision.copy(),
            "traversible": sim.planner.traversible.copy(),
            "valid_goals": self.valid_goals(),
            "scene_name": self.scene.name,
            "map_frame": self.frame.as_tuple(),
            "grid_origin": (float(self.scene.origin[0]), float(self.scene.origin[1])),
            "resolution": float(self.scene.resolution),
            "end_reason": reason,
            "collisions": int(sim.collisions),
            "pose_noise": self.noise_model is not None,
            "odometry_pose": np.asarray(sim.odometry_pose, np.float32),
            "pose_estimator": sim.matcher is not None,
        }
        if self.vector_info:
            for key in ("curve", "path", "planned_path", "goal_xy"):
                if info[key] is not None:
                    info[key] = info[key].tolist()
        return info


def make_vector_env(num_envs: int, mode: str = "sync", **env_kwargs) -> gym.vector.VectorEnv:
    """`num_envs` copies of `ExplorationEnv(**env_kwargs, vector_info=True)` in a gymnasium
    ``SyncVectorEnv`` (mode "sync") or ``AsyncVectorEnv`` (mode "async", one process each)."""
    if not isinstance(num_envs, int) or num_envs < 1:
        raise EnvError(f"num_envs must be a positive integer, got {num_envs!r}")
    if mode not in ("sync", "async"):
        raise EnvError(f"vector mode must be 'sync' or 'async', got {mode!r}")
    kwargs = dict(env_kwargs, vector_info=True)
    fns = [lambda: ExplorationEnv(**kwargs) for _ in range(num_envs)]
    if mode == "sync":
        return gym.vector.SyncVectorEnv(fns)
    # "spawn": forking a process that has JAX/numba threads running can deadlock.
    return gym.vector.AsyncVectorEnv(fns, context="spawn")
