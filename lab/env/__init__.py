"""The exploration task as a Gymnasium environment, and the agent interface.

``import lab.env`` registers ``lab/Exploration-v0`` (kwargs are `ExplorationEnv`'s).

`ExplorationEnv(scenes="train", goals=10, frame_size=128, map_size=240, mode="goal",
noise=False, pose_estimator=False, max_steps=1000, local_steps=25, render_mode=None,
render_rgb_every_step=False, vector_info=False)`

- ``reset(seed=None, options={"scene": Scene | name, "start_pose": (x, y, heading)})``.
- Observation (Dict): ``rgb [S, S, 3] uint8``; ``depth [S, S, 1] float32`` z-depth in metres
  (0-10); ``pose [3] float32`` sensor pose (x, y, heading) in the scene frame; ``map [3, M, M]
  uint8`` 0/1 channels obstacle, explored, visited (the robot's own maps, max-pooled into the
  square map frame ``info["map_frame"]`` that the G x G goal grid divides).
- ``step(action)``: goal mode, action = goal cell ``gi * G + gj`` (row ``gi`` along +y) of the
  square map frame; the FMM planner drives to the reachable cell of the robot's map nearest to
  that cell's centre (inside the cell when it holds one) for up to ``local_steps`` steps and the
  decision ends early when the goal is reached or given up (always at least one step).
  Motion mode: 0 left 10 deg, 1 right 10 deg, 2 forward 0.25 m. Reward = 0.02 x new coverage
  m^2; ``terminated`` is always False, ``truncated`` after ``max_steps`` low-level steps.
- ``env.unwrapped.step_motion(a)`` works in goal mode too (teleop; counts towards max_steps);
  ``env.unwrapped.step_goal(action, obstacle_map=None)`` is one goal decision in either mode,
  optionally planned on a given ``[H, W] bool`` obstacle map (e.g. a predicted map brought
  onto the scene grid with ``env.unwrapped.frame.to_grid(maps, scene.shape)``) plus whatever
  the robot sees during the decision.
- ``env.unwrapped``: ``scene``, ``goals``, ``sim`` (the `lab.sim.Simulator`), ``frame``
  (`lab.sim.MapFrame`), ``cell_center(action) -> (x, y)``, ``goal_of_xy(x, y) -> action``,
  ``valid_goals() -> [G*G] bool``.
- info: ``pose`` (true) and ``sensor_pose`` ``[3] float32``; ``coverage_m2``, ``coverage_ratio``,
  ``steps``; ``curve [k] float32`` (coverage m^2 after every 25 steps so far); ``path [n, 3]``
  true poses of this decision (start first); ``goal_cell`` (-1 outside goal steps);
  ``goal_xy [2]`` (the snapped goal actually driven to, None if none); ``planned_path [k, 2]``
  (the plan at the decision's start); full-resolution ``[H, W] bool`` maps on the scene grid:
  ``gt_obstacle`` (solid cells: obstacle or unknown), ``gt_explorable``, ``map_obstacle``,
  ``map_explored``, ``map_visited``; ``valid_goals [G*G] bool`` (goal cells holding a cell
  reachable on the robot's map; unknown counts as traversible, as in ANS); ``scene_name``;
  ``map_frame`` = (x0, y0, side_m). Added keys: ``map_collision`` and ``traversible``
  (the planner's maps), ``end_reason`` ("reached", "steps", "blocked", "stuck", "unreachable",
  "episode_end", "motion", "reset"), ``collisions`` (count so far), ``grid_origin`` (x, y)
  and ``resolution`` of the scene grid, ``pose_noise`` and ``pose_estimator`` (bools),
  ``odometry_pose [3]`` (the odometry chain alone: ``sensor_pose`` unless the pose estimator
  refines it), and ``frames [n, S, S, 3] uint8`` (RGB after each step) when
  ``render_rgb_every_step``.
- ``pose_estimator=True`` (with noise): the robot's pose is refined at every step by
  scan-to-map matching (`lab.sim.scanmatch`) before its maps are built, so ``sensor_pose``
  and the observation's ``pose`` are the refined pose. ``pose_estimator="true"`` puts the
  true pose there instead: no robot has it, but it bounds what any estimator could give.

Vector envs: `make_vector_env(num_envs, mode="sync" | "async", **env_kwargs)`. Gymnasium's
vector envs batch an array info only if its shape never varies, so they need
``vector_info=True`` (set by `make_vector_env`; pass it to ``gym.make_vec`` yourself), which
gives ``curve``, ``path``, ``planned_path``, ``goal_xy`` and ``frames`` as Python lists.
"""

import gymnasium as gym

from lab.env.agent import Decision, ExplorationAgent
from lab.env.exploration import MODES, SPLIT_NAMES, EnvError, ExplorationEnv, make_vector_env

ENV_ID = "lab/Exploration-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="lab.env.exploration:ExplorationEnv")

__all__ = [
    "ENV_ID",
    "MODES",
    "SPLIT_NAMES",
    "Decision",
    "EnvError",
    "ExplorationAgent",
    "ExplorationEnv",
    "make_vector_env",
]
