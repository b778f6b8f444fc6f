"""The simulator core: one robot in one scene, its sensing, its maps and its planner.

Stateful but gym-free: `lab.env.ExplorationEnv` is a thin shell around it. All coordinates are
the scene frame; maps are the scene grid (5 cm cells).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Protocol

import numba
import numpy as np

from lab.scenes.scene import FREE, ROBOT_RADIUS, Scene
from lab.sim.camera import Camera
from lab.sim.coverage import CURVE_EVERY
from lab.sim.mapping import DU_SCALE, Mapper
from lab.sim.motion import FORWARD, TURN_LEFT, apply_motion, commanded_delta, disk_clear
from lab.sim.noise import NoiseModel, compose, relative_motion
from lab.sim.planner import Planner
from lab.sim.scanmatch import ScanMatcher


class PoseEstimator(Protocol):
    """What refines the odometry at every step (`ScanMatcher`, `lab.sim.framematch`)."""

    def reset(self, extent: tuple[float, float], origin: tuple[float, float]) -> None: ...

    def update(self, depth: np.ndarray, guess: tuple[float, float, float],
               prior_std: tuple[float, float] | None) -> tuple[float, float, float]: ...


class TruePose:
    """The perfect pose estimator: the true pose at every step. Not a robot's estimator but an
    upper bound, what any pose estimator could give an agent under noise
    (``Simulator(pose_estimator="true")``)."""

    def __init__(self, sim: Simulator):
        self._sim = sim

    def reset(self, extent: tuple[float, float], origin: tuple[float, float]) -> None:
        pass

    def update(self, depth: np.ndarray, guess: tuple[float, float, float],
               prior_std: tuple[float, float] | None) -> tuple[float, float, float]:
        return self._sim.true_pose


COLLISION_THRESHOLD = 0.20  # a forward step shorter than this is a collision (ANS)
STUCK_COLLISIONS = 3  # consecutive collisions that give up a goal
NO_PROGRESS_STEPS = 30  # steps without getting closer that give up a goal


@dataclasses.dataclass(frozen=True)
class NavResult:
    """What one goal-directed decision did.

    Attributes:
      path: ``[n, 3] float32`` true poses, the start pose first.
      planned_path: ``[k, 2] float32`` the plan at the decision's start (metres).
      goal_rc: the (row, col) cell actually driven to (snapped), or None.
      goal_xy: its metric centre, or None.
      reason: "reached", "steps", "blocked", "stuck", "unreachable" or "episode_end".
      frames: ``[n-1, S, S, 3] uint8`` RGB after each step when rendering every step, else None.
    """

    path: np.ndarray
    planned_path: np.ndarray
    goal_rc: tuple[int, int] | None
    goal_xy: tuple[float, float] | None
    reason: str
    frames: np.ndarray | None


@numba.njit(cache=True, nogil=True)
def _segment_cells(x0, y0, x1, y1, ox, oy, res, H, W):
    """``[n, 2] int64`` grid cells along a segment, sampled every half cell, in order."""
    n = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.5 * res))))
    out = np.empty((n + 1, 2), np.int64)
    k = 0
    for s in range(n + 1):
        t = s / n
        j = int(math.floor((x0 + t * (x1 - x0) - ox) / res))
        i = int(math.floor((y0 + t * (y1 - y0) - oy) / res))
        if 0 <= i < H and 0 <= j < W and (k == 0 or out[k - 1, 0] != i or out[k - 1, 1] != j):
            out[k, 0] = i
            out[k, 1] = j
            k += 1
    return out[:k]


class Simulator:
    """Robot + camera + mapper + planner over one scene.

    Attributes:
      true_pose, sensor_pose: (x, y, heading). The sensor pose is the robot's own estimate,
        which its maps and plans use: odometry, refined with `pose_estimator` (True: scan
        matching, `ScanMatcher`; "true": `TruePose`, the bound a perfect estimator gives; or a
        factory of any `PoseEstimator`, one per episode).
      odometry_pose: the odometry chain alone, for reports (sensor_pose without a pose
        estimator or any correction given to the env).
      steps: low-level steps taken this episode.
      curve: coverage m^2 after every CURVE_EVERY steps.
      visited: ``[H, W] bool`` cells the sensor pose passed through.
    """

    def __init__(
        self,
        scene: Scene,
        frame_size: int = 128,
        noise: NoiseModel | None = None,
        rng: np.random.Generator | None = None,
        render_rgb_every_step: bool = False,
        pose_estimator: bool | str | Callable[[], PoseEstimator] = False,
    ):
        self.scene = scene
        self.camera = Camera(scene, frame_size)
        self.noise = noise
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.render_rgb_every_step = bool(render_rgb_every_step)
        # only noise makes the sensor pose wrong, so only then is there anything to refine
        if noise is None or pose_estimator is False:
            self.matcher = None
        elif pose_estimator is True:
            self.matcher = ScanMatcher()
        elif isinstance(pose_estimator, str) and pose_estimator == "true":
            self.matcher = TruePose(self)
        elif callable(pose_estimator):
            self.matcher = pose_estimator()
        else:
            raise ValueError("pose_estimator must be True, False, \"true\" or a factory of "
                             f"pose estimators, got {pose_estimator!r}")
        self._prior_std = (0.0, 0.0)
        self.solid = np.ascontiguousarray(scene.grid != FREE)
        self.explorable = np.ascontiguousarray(scene.explorable, bool)
        self.explorable_cells = int(self.explorable.sum())
        self.res = scene.resolution
        self.timing = {"render": 0.0, "mapping": 0.0, "planning": 0.0, "matching": 0.0}

    # -- episode -------------------------------------------------------------------------
    def reset(self, start_pose: tuple[float, float, float]) -> None:
        x, y, th = (float(v) for v in start_pose)
        ox, oy = self.scene.origin
        if not all(math.isfinite(v) for v in (x, y, th)):
            raise ValueError(f"start pose {start_pose!r} is not finite")
        if not disk_clear(self.solid, ox, oy, self.res, x, y, ROBOT_RADIUS):
            raise ValueError(
                f"start pose ({x:.3f}, {y:.3f}) puts the robot (radius "
                f"{ROBOT_RADIUS} m) into an obstacle or outside scene "
                f"{self.scene.name!r}"
            )
        th = (th + math.pi) % (2 * math.pi) - math.pi
        shape = self.scene.shape
        self.true_pose = (x, y, th)
        self.sensor_pose = (x, y, th)
        self.odometry_pose = (x, y, th)
        self.steps = 0
        self.mapper = Mapper(shape, self.scene.origin, self.res, self.explorable)
        # coverage uses the true pose (as ANS); without noise it is the robot's own map
        self.truth = (
            Mapper(shape, self.scene.origin, self.res, self.explorable) if self.noise else None
        )
        self.planner = Planner(shape, self.scene.origin, self.res)
        if self.matcher is not None:
            self.matcher.reset((shape[1] * self.res, shape[0] * self.res), self.scene.origin)
        self._decision_planner: Planner | None = None  # planning on a given map (one decision)
        self.visited = np.zeros(shape, bool)
        self.collisions = 0
        self._collision_cells: np.ndarray | None = None  # what the last collision marked
        self._col_width = 1
        self.curve: list[float] = []
        self.last_rgb: np.ndarray | None = None
        self._mark_visited(self.sensor_pose, self.sensor_pose)
        self._sense(rgb=True)

    @property
    def covered_cells(self) -> int:
        return (self.truth or self.mapper).covered_cells

    @property
    def coverage_m2(self) -> float:
        return self.covered_cells * self.res * self.res

    @property
    def coverage_ratio(self) -> float:
        return self.covered_cells / max(self.explorable_cells, 1)

    @property
    def coverage_explored(self) -> np.ndarray:
        """``[H, W] bool`` explored map the metric counts (true-pose map under noise)."""
        return (self.truth or self.mapper).explored

    # -- sensing ---------------------------------------------------------------------------
    def _sense(self, rgb: bool, full: bool = True) -> None:
        """Render at the true pose and map with the sensor pose. With ``full=False`` only the
        depth columns the mapper reads are rendered (the frame is completed on demand)."""
        t0 = time.perf_counter()
        if full or rgb:
            frame, depth = self.camera.render(self.true_pose, rgb=rgb)
            self.last_depth = depth
            self._depth_full = True
        else:
            frame, depth = None, self.camera.render_depth_columns(self.true_pose, DU_SCALE)
            self._depth_full = False
        t1 = time.perf_counter()
        self.last_rgb = frame if rgb else None
        if self.matcher is not None:
            self.sensor_pose = self.matcher.update(
                depth, self.sensor_pose, self._prior_std if self.steps > 0 else None)
            t1b = time.perf_counter()
            self.timing["matching"] += t1b - t1
            t1 = t1b
        new_obs = self.mapper.integrate(depth, self.sensor_pose)
        if self.truth is not None:
            self.truth.integrate(depth, self.true_pose)
        t2 = time.perf_counter()
        if len(new_obs):
            self.planner.add_obstacles(new_obs)
            if self._decision_planner is not None:
                self._decision_planner.add_obstacles(new_obs)
        t3 = time.perf_counter()
        self.timing["render"] += t1 - t0
        self.timing["mapping"] += t2 - t1
        self.timing["planning"] += t3 - t2

    def rgb(self) -> np.ndarray:
        """RGB frame at the current pose (rendered now if the last step skipped it)."""
        if self.last_rgb is None:
            self.last_rgb, self.last_depth = self.camera.render(self.true_pose, rgb=True)
            self._depth_full = True
        return self.last_rgb

    def depth(self) -> np.ndarray:
        """``[S, S] float32`` depth frame at the current pose (completed now if needed)."""
        if not self._depth_full:
            self.last_rgb, self.last_depth = self.camera.render(self.true_pose, rgb=True)
            self._depth_full = True
        return self.last_depth

    def _cells_on_segment(self, p0, p1) -> np.ndarray:
        ox, oy = self.scene.origin
        return _segment_cells(
            p0[0], p0[1], p1[0], p1[1], ox, oy, self.res, self.scene.shape[0], self.scene.shape[1]
        )

    def _mark_visited(self, p0, p1) -> None:
        cells = self._cells_on_segment(p0, p1)
        self.visited[cells[:, 0], cells[:, 1]] = True
        self.planner.add_visited(cells)
        if self._decision_planner is not None:
            self._decision_planner.add_visited(cells)

    def _mark_collision(self, p0) -> None:
        """ANS: cells 15-20 cm ahead of the pre-move sensor pose, `col_width` wide."""
        x1, y1, t1 = p0
        c, s = math.cos(t1), math.sin(t1)
        cells = []
        for i in range(2):
            for j in range(self._col_width):
                a = (i + 3) * self.res
                b = (j - self._col_width // 2) * self.res
                wx = x1 + a * c + b * s
                wy = y1 + a * s - b * c
                r, cc = self.scene.world_to_cell(wx, wy)
                cells.append((int(r), int(cc)))
        self._collision_cells = np.asarray(cells, np.int64)
        self.planner.add_collisions(self._collision_cells)
        if self._decision_planner is not None:
            self._decision_planner.add_collisions(self._collision_cells)

    def _unpin(self) -> None:
        """After STUCK_COLLISIONS forward collisions in a row, the cells the last one marked
        stop being forced traversible by an earlier visit (`Planner.unforce`), in the planners
        `_mark_collision` marks, so the next plan turns away instead of repeating the step."""
        cells = self._collision_cells
        if cells is None:
            return
        here = self.planner.cell_of(*self.sensor_pose[:2])
        own = (cells[:, 0] == int(here[0])) & (cells[:, 1] == int(here[1]))
        cells = cells[~own]  # the robot's own cell stays traversible
        self.planner.unforce(cells)
        if self._decision_planner is not None:
            self._decision_planner.unforce(cells)

    # -- motion ----------------------------------------------------------------------------
    def step_motion(self, action: int, rgb: bool | None = None) -> bool:
        """One low-level step: move, sense, map. Returns True when it was a collision."""
        delta = self.noise.actuation(action, self.rng) if self.noise else commanded_delta(action)
        p0, s0 = self.true_pose, self.sensor_pose
        p1 = apply_motion(self.solid, self.scene.origin, self.res, p0, delta, ROBOT_RADIUS)
        rel = relative_motion(p0, p1)
        if self.noise:
            e = self.noise.sensor(action, self.rng)
            rel = (rel[0] + e[0], rel[1] + e[1], rel[2] + e[2])
            self._prior_std = self.noise.sensor_std(action)
        s1 = compose(s0, rel)
        self.odometry_pose = compose(self.odometry_pose, rel)
        self.true_pose, self.sensor_pose = p1, s1
        self.steps += 1
        collided = False
        if action == FORWARD:
            moved = math.hypot(s1[0] - s0[0], s1[1] - s0[1])
            if abs(s1[0] - s0[0]) < 0.05 and abs(s1[1] - s0[1]) < 0.05:
                self._col_width = min(self._col_width + 2, 9)
            else:
                self._col_width = 1
            if moved < COLLISION_THRESHOLD:
                collided = True
                self.collisions += 1
                self._mark_collision(s0)
        want = self.render_rgb_every_step if rgb is None else rgb
        if self.matcher is None:
            self._mark_visited(s0, s1)
            self._sense(rgb=want, full=want)
        else:  # the step's path is marked with the refined pose
            self._sense(rgb=want, full=want)
            self._mark_visited(s0, self.sensor_pose)
        if self.steps % CURVE_EVERY == 0:
            self.curve.append(self.coverage_m2)
        return collided

    # -- goal-directed driving ---------------------------------------------------------------
    def _snap(self, planner: Planner, target_xy, region) -> tuple[int, int] | None:
        r, c = planner.cell_of(*self.sensor_pose[:2])
        tr, tc = planner.cell_of(*target_xy)
        return planner.nearest_reachable((tr, tc), r, c, region)

    def planner_for(self, obstacle_map: np.ndarray) -> Planner:
        """A planner whose obstacles are `obstacle_map` plus what the robot has seen, with the
        robot's collisions and visited cells (e.g. to plan on a predicted map)."""
        m = np.asarray(obstacle_map, bool)
        if m.shape != self.scene.shape:
            raise ValueError(
                f"obstacle map has shape {m.shape}, expected the scene grid's {self.scene.shape}"
            )
        p = Planner(self.scene.shape, self.scene.origin, self.res)
        p.add_obstacles(np.argwhere(m | self.mapper.obstacle))
        p.add_collisions(np.argwhere(self.planner.collision))
        p.add_visited(np.argwhere(self.planner.forced))  # the visits, less any `_unpin`ned
        return p

    def navigate(
        self,
        target_xy: tuple[float, float],
        region: tuple[int, int, int, int] | None,
        max_steps: int,
        episode_steps: int,
        obstacle_map: np.ndarray | None = None,
    ) -> NavResult:
        """Drive towards `target_xy`; see `_navigate`. With `obstacle_map` (``[H, W] bool`` on
        the scene grid) this decision plans on that map plus everything seen meanwhile."""
        if obstacle_map is None:
            return self._navigate(self.planner, target_xy, region, max_steps, episode_steps)
        self._decision_planner = self.planner_for(obstacle_map)
        try:
            return self._navigate(
                self._decision_planner, target_xy, region, max_steps, episode_steps
            )
        finally:
            self._decision_planner = None

    # Kept whole: splitting the step loop would pass its dozen navigation-state locals each step.
    def _navigate(
        self,
        planner: Planner,
        target_xy: tuple[float, float],
        region: tuple[int, int, int, int] | None,
        max_steps: int,
        episode_steps: int,
    ) -> NavResult:
        """Drive towards `target_xy` with the FMM planner for up to `max_steps` steps.

        The goal is snapped to the reachable cell of the robot's map nearest to `target_xy`,
        preferring cells inside `region` (the goal cell), and re-snapped whenever it becomes
        blocked or unreachable. The decision ends when the goal is reached, given up (blocked:
        nothing near the robot gets closer; stuck: repeated collisions, which also unpin the
        cells they marked (`_unpin`), or no progress), after
        `max_steps`, or at `episode_steps`. It always takes at least one step (a left turn
        when there is nothing to drive), so that every decision advances the episode.
        """
        path = [self.true_pose]
        frames: list[np.ndarray] = []
        t0 = time.perf_counter()
        goal = self._snap(planner, target_xy, region)
        reason = "steps"
        planned = np.zeros((0, 2), np.float32)
        if goal is None:
            reason = "unreachable"
        else:
            planner.set_goal(goal)
            planned = planner.path(*self.sensor_pose[:2])
        self.timing["planning"] += time.perf_counter() - t0
        best = math.inf
        since_progress = 0
        consecutive = 0
        taken = 0
        while goal is not None and taken < max_steps:
            if self.steps >= episode_steps:
                reason = "episode_end"
                break
            t0 = time.perf_counter()
            plan = None
            for _ in range(3):  # re-target a goal that became blocked or unreachable
                if planner.traversible[goal]:
                    plan = planner.step(*self.sensor_pose)
                    if math.isfinite(plan.distance):
                        break
                new = self._snap(planner, target_xy, region)
                if new is None:
                    plan = None
                    break
                goal = new
                planner.set_goal(goal)
                plan = None
            self.timing["planning"] += time.perf_counter() - t0
            if plan is None:
                reason = "unreachable"
                break
            if plan.reached:
                reason = "reached"
                break
            if plan.replan:
                reason = "blocked"
                break
            if plan.distance < best - 1e-6:
                best, since_progress = plan.distance, 0
            else:
                since_progress += 1
            collided = self.step_motion(plan.action)
            taken += 1
            path.append(self.true_pose)
            if self.render_rgb_every_step:
                frames.append(self.last_rgb)
            consecutive = (
                consecutive + 1 if collided else (0 if plan.action == FORWARD else consecutive)
            )
            if consecutive >= STUCK_COLLISIONS or since_progress >= NO_PROGRESS_STEPS:
                if consecutive >= STUCK_COLLISIONS:
                    self._unpin()
                reason = "stuck"
                break
        if taken == 0 and self.steps < episode_steps:
            self.step_motion(TURN_LEFT)
            path.append(self.true_pose)
            if self.render_rgb_every_step:
                frames.append(self.last_rgb)
        if self.steps >= episode_steps and reason == "steps":
            reason = "episode_end"
        goal_xy = None
        if goal is not None:
            gx, gy = self.scene.cell_to_world(goal[0], goal[1])
            goal_xy = (float(gx), float(gy))
        return NavResult(
            path=np.asarray(path, np.float32),
            planned_path=planned,
            goal_rc=goal,
            goal_xy=goal_xy,
            reason=reason,
            frames=np.stack(frames) if frames else None,
        )
