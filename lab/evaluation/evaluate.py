"""Run an agent for whole episodes and summarise coverage as `lab eval` reports it.

Per episode and as means over episodes (``mean_<key>``, ``std_<key>``):
  coverage_ratio_500 (every agent): the coverage ratio at step 500 (the episode's end if it
    is shorter), where the order in which rooms are visited shows before everything is seen;
  auc_ratio (every agent): the coverage ratio averaged over the episode's curve (one point
    every CURVE_EVERY steps), so an agent that covers early scores higher;
  sensor_pose_error_m (every agent, with pose noise): the robot's own pose error (m) at each
    decision, averaged over the episode (the odometry refined by the env's pose estimator,
    if it runs one);
  odometry_pose_error_m (with pose noise): the same for the odometry alone, beside it (equal
    to it without a pose estimator);
  end_sensor_pose_error_m, end_odometry_pose_error_m (with pose noise): both at the episode's
    end, after its last step;
  obstacle_iou, explored_iou, pose_error_m (agents with a SLAM head, e.g. NTS): the metrics
    of the decision's root decoding (`lab.nts.slam_metrics`), averaged over the decisions;
  tree_depth, simulations (agents that search): the median over decisions of each tree's
    deepest created node, and the tree's simulations.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from lab.env.exploration import SPLIT_NAMES, ExplorationEnv
from lab.scenes.scene import Scene
from lab.sim.coverage import CURVE_EVERY

# per-decision metrics an agent may put in `Decision.extras` (averaged per episode)
SLAM_KEYS = ("obstacle_iou", "explored_iou", "pose_error_m")
# episode metrics summarised as mean/std over the episodes that have them
EPISODE_KEYS = ("coverage_ratio_500", "auc_ratio", "sensor_pose_error_m", "odometry_pose_error_m",
                "end_sensor_pose_error_m", "end_odometry_pose_error_m", *SLAM_KEYS,
                "tree_depth", "simulations")


def pose_errors(info: dict) -> tuple[float, float]:
    """(the robot's own pose error, the odometry's) in metres against the true pose."""
    true = np.asarray(info["pose"][:2], np.float64)
    return (float(np.hypot(*(np.asarray(info["sensor_pose"][:2]) - true))),
            float(np.hypot(*(np.asarray(info["odometry_pose"][:2]) - true))))


def auc_ratio(curve: Sequence[float], explorable_m2: float, final_ratio: float) -> float:
    """Mean coverage ratio over an episode's curve (m^2 samples); ``final_ratio`` when the
    episode was too short to sample it."""
    if explorable_m2 <= 0:
        raise ValueError(f"explorable_m2 must be > 0, got {explorable_m2}")
    if len(curve) == 0:
        return float(final_ratio)
    return float(np.mean(np.asarray(curve, np.float64)) / explorable_m2)


def coverage_at(curve: Sequence[float], step: int, explorable_m2: float,
                final_ratio: float) -> float:
    """The coverage ratio after ``step`` steps from an episode's curve (one point every
    CURVE_EVERY steps); ``final_ratio`` when the episode ended before it was sampled."""
    k = step // CURVE_EVERY - 1
    if step % CURVE_EVERY or k < 0:
        raise ValueError(f"step must be a positive multiple of {CURVE_EVERY}, got {step}")
    if k >= len(curve):
        return float(final_ratio)
    return float(curve[k]) / explorable_m2


def _tree_stats(tree) -> tuple[int, int] | None:
    """(deepest created node, simulations) of a `TreeView`, or None without a tree."""
    depth = getattr(tree, "depth", None)
    if depth is None:
        return None
    created = np.asarray(tree.visits) > 0
    created[0] = True
    return int(np.asarray(depth)[created].max()), int(len(depth) - 1)


def expand_scenes(scenes: str | Scene | Sequence[str | Scene], episodes: int) -> list[str | Scene]:
    """One scene reference per episode.

    A split name stands for its first `episodes` scenes (one episode each); any other name,
    path or `Scene` gets `episodes` episodes.
    """
    if isinstance(scenes, (str, Scene)):
        scenes = [scenes]
    if not scenes:
        raise ValueError("no scenes to evaluate on")
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    out: list[str | Scene] = []
    for ref in scenes:
        if isinstance(ref, str) and ref in SPLIT_NAMES:
            out.extend(f"{ref}-{i}" for i in range(episodes))
        else:
            out.extend([ref] * episodes)
    return out


def _scene(ref: str | Scene) -> Scene:
    if isinstance(ref, Scene):
        return ref
    for split in SPLIT_NAMES:
        if ref.startswith(split + "-") and ref[len(split) + 1 :].isdigit():
            from lab.scenes import split_scene

            return split_scene(split, int(ref[len(split) + 1 :]))
    from lab.scenes import load_scene

    return load_scene(ref)


def run_episode(env: ExplorationEnv, agent, scene: Scene, seed: int,
                pose_correction: bool = True) -> dict[str, Any]:
    """One episode of `agent` on `scene`; returns its JSON record. With ``pose_correction``
    False an agent's own ``corrected_pose`` is not passed on (the robot keeps its odometry)."""
    obs, info = env.reset(seed=seed, options={"scene": scene})
    agent.reset(obs, info, seed=seed)
    t0 = time.perf_counter()
    decisions = 0
    per_decision: dict[str, list[float]] = {}
    trees: list[tuple[int, int]] = []
    while True:
        decision = agent.act(obs, info)
        extras = decision.extras or {}
        for key in SLAM_KEYS:
            if key in extras:
                per_decision.setdefault(key, []).append(float(extras[key]))
        if info.get("pose_noise"):
            sensor_err, odometry_err = pose_errors(info)
            per_decision.setdefault("sensor_pose_error_m", []).append(sensor_err)
            per_decision.setdefault("odometry_pose_error_m", []).append(odometry_err)
        stats = _tree_stats(decision.tree)
        if stats is not None:
            trees.append(stats)
        # An agent may hand the planner its own obstacle map for this decision (NTS with
        # planner_map="predicted": the SLAM head's map, the paper's choice) and its corrected
        # pose (NTS under pose noise: the SLAM head's pose, as ANS's pose estimator).
        obstacle_map = extras.get("planner_obstacle")
        corrected = extras.get("corrected_pose") if pose_correction else None
        if obstacle_map is None and corrected is None:
            obs, _, terminated, truncated, info = env.step(decision.action)
        else:
            obs, _, terminated, truncated, info = env.step_goal(
                decision.action, obstacle_map=obstacle_map, sensor_pose=corrected)
        decisions += 1
        if terminated or truncated:
            break
    record = {
        "scene": scene.name,
        "seed": int(seed),
        "coverage_m2": round(float(info["coverage_m2"]), 4),
        "coverage_ratio": round(float(info["coverage_ratio"]), 5),
        "curve": [round(float(v), 4) for v in info["curve"]],
        "explorable_m2": round(float(scene.explorable_m2), 4),
        "steps": int(info["steps"]),
        "decisions": decisions,
        "collisions": int(info["collisions"]),
        "wall_s": round(time.perf_counter() - t0, 3),
        "coverage_ratio_500": round(coverage_at(info["curve"], 500, scene.explorable_m2,
                                                info["coverage_ratio"]), 5),
        "auc_ratio": round(auc_ratio(info["curve"], scene.explorable_m2,
                                     info["coverage_ratio"]), 5),
    }
    for key, vals in per_decision.items():
        record[key] = round(float(np.mean(vals)), 5)
    if info.get("pose_noise"):
        sensor_err, odometry_err = pose_errors(info)
        record["end_sensor_pose_error_m"] = round(sensor_err, 5)
        record["end_odometry_pose_error_m"] = round(odometry_err, 5)
    if trees:
        record["tree_depth"] = float(np.median([d for d, _ in trees]))
        record["simulations"] = int(np.median([n for _, n in trees]))
    return record


def evaluate(
    agent,
    scenes: str | Scene | Sequence[str | Scene] = "val",
    episodes: int = 1,
    seed: int = 0,
    max_steps: int = 1000,
    env_kwargs: dict | None = None,
    progress=None,
    pose_correction: bool = True,
) -> dict[str, Any]:
    """Evaluate `agent` and return the JSON of `lab eval`.

    Args:
      agent: an `ExplorationAgent`; its ``goals`` (default 10) sets the goal grid, and an
        optional ``env_kwargs`` attribute (e.g. the frame size it was trained with) is passed
        to the env.
      scenes: split names, scene names/paths or `Scene` objects (see `expand_scenes`).
      episodes: per scene reference (a split: that many of its scenes).
      seed: episode i uses seed ``seed + i``.
      max_steps: episode length (1000 as ANS; shorter only for quick checks).
      progress: optional callable(done, total).
      pose_correction: pass an agent's ``corrected_pose`` on to the env (NTS's SLAM-head
        correction under noise when the env runs no pose estimator); False keeps the raw
        odometry.
    Returns:
      ``{"agent", "goals", "max_steps", "episodes": [{"scene", "seed", "coverage_m2",
      "coverage_ratio", "curve", "auc_ratio", ...}], "mean_coverage_ratio",
      "std_coverage_ratio", "mean_coverage_m2", "std_coverage_m2", "mean_curve_m2",
      "mean_curve_ratio"}`` plus ``mean_<key>``/``std_<key>`` of every `EPISODE_KEYS` entry
      the episodes have (see the module docstring).
    """
    refs = expand_scenes(scenes, episodes)
    goals = int(getattr(agent, "goals", 10))
    kwargs = dict(getattr(agent, "env_kwargs", None) or {})
    kwargs.update(env_kwargs or {})
    kwargs.update(goals=goals, max_steps=int(max_steps))
    loaded = [_scene(r) for r in refs]  # fail early, before any episode runs
    env = ExplorationEnv(scenes=loaded[0], **kwargs)
    records = []
    for i, scene in enumerate(loaded):
        records.append(run_episode(env, agent, scene, seed + i, pose_correction))
        if progress is not None:
            progress(i + 1, len(loaded))
    ratios = np.array([r["coverage_ratio"] for r in records])
    m2 = np.array([r["coverage_m2"] for r in records])
    n_curve = min(len(r["curve"]) for r in records)
    curves = np.array([r["curve"][:n_curve] for r in records], np.float64).reshape(
        len(records), n_curve
    )
    areas = np.array([r["explorable_m2"] for r in records])[:, None]
    out = {
        "agent": getattr(agent, "name", type(agent).__name__),
        "goals": goals,
        "max_steps": int(max_steps),
        "episodes": records,
        "mean_coverage_ratio": round(float(ratios.mean()), 5),
        "std_coverage_ratio": round(float(ratios.std()), 5),
        "mean_coverage_m2": round(float(m2.mean()), 4),
        "std_coverage_m2": round(float(m2.std()), 4),
        "mean_curve_m2": [round(float(v), 4) for v in curves.mean(0)],
        "mean_curve_ratio": [round(float(v), 5) for v in (curves / areas).mean(0)],
    }
    for key in EPISODE_KEYS:
        vals = [r[key] for r in records if key in r]
        if vals:
            out[f"mean_{key}"] = round(float(np.mean(vals)), 5)
            out[f"std_{key}"] = round(float(np.std(vals)), 5)
    return out
