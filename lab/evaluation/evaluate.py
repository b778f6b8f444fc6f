"""Run an agent for whole episodes and summarise coverage as `lab eval` reports it."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from lab.env.exploration import SPLIT_NAMES, ExplorationEnv
from lab.scenes.scene import Scene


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


def run_episode(env: ExplorationEnv, agent, scene: Scene, seed: int) -> dict[str, Any]:
    """One episode of `agent` on `scene`; returns its JSON record."""
    obs, info = env.reset(seed=seed, options={"scene": scene})
    agent.reset(obs, info, seed=seed)
    t0 = time.perf_counter()
    decisions = 0
    while True:
        decision = agent.act(obs, info)
        # An agent may hand the planner its own obstacle map for this decision (NTS with
        # planner_map="predicted": the SLAM head's map, the paper's choice).
        obstacle_map = (decision.extras or {}).get("planner_obstacle")
        if obstacle_map is None:
            obs, _, terminated, truncated, info = env.step(decision.action)
        else:
            obs, _, terminated, truncated, info = env.step_goal(decision.action,
                                                                obstacle_map=obstacle_map)
        decisions += 1
        if terminated or truncated:
            break
    return {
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
    }


def evaluate(
    agent,
    scenes: str | Scene | Sequence[str | Scene] = "val",
    episodes: int = 1,
    seed: int = 0,
    max_steps: int = 1000,
    env_kwargs: dict | None = None,
    progress=None,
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
    Returns:
      ``{"agent", "goals", "max_steps", "episodes": [{"scene", "seed", "coverage_m2",
      "coverage_ratio", "curve", ...}], "mean_coverage_ratio", "std_coverage_ratio",
      "mean_coverage_m2", "std_coverage_m2", "mean_curve_m2", "mean_curve_ratio"}``.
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
        records.append(run_episode(env, agent, scene, seed + i))
        if progress is not None:
            progress(i + 1, len(loaded))
    ratios = np.array([r["coverage_ratio"] for r in records])
    m2 = np.array([r["coverage_m2"] for r in records])
    n_curve = min(len(r["curve"]) for r in records)
    curves = np.array([r["curve"][:n_curve] for r in records], np.float64).reshape(
        len(records), n_curve
    )
    areas = np.array([r["explorable_m2"] for r in records])[:, None]
    return {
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
