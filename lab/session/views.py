"""Pure converters from agent and env outputs to the plain arrays a snapshot carries.

`episode_view` is the episode part of `Session.snapshot()`: it reads an `Episode` and copies
everything out, so a view can never change (or be changed by) the live episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lab.sim import CURVE_EVERY

TREE_FIELDS = ("parent", "action", "visits", "value", "q", "prior", "reward", "depth")


def tree_arrays(tree: Any) -> dict[str, np.ndarray] | None:
    """A `lab.agent.TreeView` (or anything with its fields) -> dict of numpy copies.

    Every array is ``[N]``; node 0 is the root (``parent == -1``, ``action == -1``).
    Fields a tree lacks are left out, except ``depth``, which is derived from ``parent``.
    """
    if tree is None:
        return None
    out: dict[str, np.ndarray] = {}
    for name in TREE_FIELDS:
        value = getattr(tree, name, None)
        if value is not None:
            out[name] = np.array(value, copy=True)
    if "parent" not in out:
        return None
    if "depth" not in out:
        out["depth"] = node_depths(out["parent"])
    return out


def node_depths(parent: np.ndarray) -> np.ndarray:
    """Depth of each node from its parent index (root 0). ``parent [N] -> [N]``.

    Unreachable entries (e.g. unexpanded slots with parent -1 besides the root) get depth 0.
    """
    n = parent.shape[0]
    depth = np.zeros(n, np.int64)
    for i in range(n):
        d, j, hops = 0, i, 0
        while j > 0 and parent[j] >= 0 and hops <= n:
            j = int(parent[j])
            d += 1
            hops += 1
        depth[i] = d
    return depth


def expanded_nodes(tree: dict[str, np.ndarray]) -> np.ndarray:
    """Indices of the nodes the search actually created: the root and nodes with a parent."""
    parent = tree["parent"]
    keep = parent >= 0
    keep[0] = True
    if "visits" in tree:
        keep &= (tree["visits"] > 0) | (np.arange(parent.shape[0]) == 0)
    return np.flatnonzero(keep)


def as_pose(value: Any) -> np.ndarray:
    """Any ``(x, y, heading)`` -> ``[3] float64``."""
    return np.asarray(value, np.float64).reshape(3).copy()


def as_path(value: Any, width: int) -> np.ndarray:
    """A list of points -> ``[n, width] float64`` (``[0, width]`` for None/empty)."""
    if value is None:
        return np.zeros((0, width))
    arr = np.asarray(value, np.float64)
    if arr.size == 0:
        return np.zeros((0, width))
    return arr.reshape(-1, arr.shape[-1])[:, :width].copy()


MAP_NAMES = ("gt_obstacle", "gt_explorable", "map_obstacle", "map_explored", "map_visited")


def episode_view(ep: Any, goals: int) -> dict:
    """An `lab.session.episode.Episode` -> the episode's keys of `Session.snapshot()` (copies).

    Keys (M = map cells of the square map frame, H x W = the scene grid, G = goals):
      scene, seed, decisions, steps, done, coverage_m2, coverage_ratio, goals,
      max_steps (steps per episode), local_steps (steps per decision at most),
      curve_every (steps between curve samples),
      scene_origin (x, y), resolution, explorable_m2, pose [3], sensor_pose [3],
      trajectory [T, 3], rgb [S, S, 3] uint8, depth [S, S] float32, obs_map [3, M, M] uint8,
      map_frame (x0, y0, side_m), curve [n], goal_cell, goal_xy [2] or None,
      planned_path [n, 2], last_path [n, 3], agent_action, hand_picked, reward, value,
      weights [G*G] or None, valid_goals [G*G] bool or None, tree (dict of [N]) or None,
      predicted_map [2, M, M] float32 or None, predicted_pose [3] or None,
      and the [H, W] bool maps of `MAP_NAMES`.
    """
    obs, info, last = ep.obs, ep.info, ep.last
    decision = last.decision if last else None
    extras = dict(decision.extras) if decision is not None and decision.extras else {}
    depth = np.asarray(obs["depth"], np.float32)
    view = {
        "scene": ep.scene.name,
        "seed": ep.seed,
        "decisions": ep.decisions,
        "steps": int(info.get("steps", 0)),
        "done": ep.done,
        "coverage_m2": float(info.get("coverage_m2", 0.0)),
        "coverage_ratio": float(info.get("coverage_ratio", 0.0)),
        "goals": goals,
        "max_steps": int(ep.env.unwrapped.max_steps),
        "local_steps": int(ep.env.unwrapped.local_steps),
        "curve_every": CURVE_EVERY,
        "scene_origin": tuple(float(v) for v in ep.scene.origin),
        "resolution": float(ep.scene.resolution),
        "explorable_m2": float(ep.scene.explorable_m2),
        "pose": as_pose(info["pose"]),
        "sensor_pose": as_pose(info.get("sensor_pose", obs["pose"])),
        "trajectory": np.concatenate(ep.trajectory, axis=0),
        "rgb": np.array(obs["rgb"], np.uint8),
        "depth": depth.reshape(depth.shape[0], depth.shape[1]).copy(),
        "obs_map": np.array(obs["map"], np.uint8),
        "map_frame": tuple(float(v) for v in info["map_frame"]),
        "curve": np.asarray(info.get("curve", []), np.float64).copy(),
        "goal_cell": goal_cell(info.get("goal_cell")),
        "goal_xy": finite_xy(info.get("goal_xy")),
        "planned_path": as_path(info.get("planned_path"), 2),
        "last_path": as_path(info.get("path"), 3),
        "agent_action": None if last is None else last.agent_action,
        "hand_picked": False if last is None else last.hand_picked,
        "reward": None if last is None else last.reward,
        "value": None if decision is None or decision.value is None else float(decision.value),
        "weights": None
        if decision is None or decision.weights is None
        else np.asarray(decision.weights, np.float64).copy(),
        "valid_goals": None
        if info.get("valid_goals") is None
        else np.asarray(info["valid_goals"], bool).copy(),
        "tree": None if decision is None else tree_arrays(decision.tree),
        "predicted_map": None
        if extras.get("predicted_map") is None
        else np.array(extras["predicted_map"], np.float32),
        "predicted_pose": None
        if extras.get("predicted_pose") is None
        else as_pose(extras["predicted_pose"]),
    }
    for name in MAP_NAMES:
        view[name] = np.array(info[name], bool)
    return view


def goal_cell(value: Any) -> int | None:
    """The env reports -1 (or None) when the last step was not a goal step."""
    if value is None or int(value) < 0:
        return None
    return int(value)


def finite_xy(value: Any) -> np.ndarray | None:
    if value is None:
        return None
    xy = np.asarray(value, np.float64).reshape(-1)[:2].copy()
    return xy if xy.shape == (2,) and np.all(np.isfinite(xy)) else None
