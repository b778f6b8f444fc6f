"""The recording format's one validator: a recording file is data from outside.

`read_recording(path)` reads a recording through the bounded npz reader (`lab.safezip`:
every member sized from its header before it is allocated) and checks, against named limits
(`lab.limits`), everything `lab.session.recording.Recording` will ever index: the meta schema
(types, finiteness, ranges), every array's presence, dtype and shape, the frame counts, the
ragged offsets, the tree fields, and the header of every stored image. A file either passes,
and then every frame of it can be shown, or is refused with one SessionError line; nothing is
kept from a refused file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from lab import limits
from lab.safezip import READ_ERRORS, read_npz
from lab.session.errors import SessionError
from lab.session.validators import shown_path
from lab.session.views import TREE_FIELDS

FORMAT = "nts-lab-recording"
VERSION = 1
KINDS = (0, 1, 2)  # reset, decision, teleop
LIVE_MAPS = ("map_obstacle", "map_explored", "map_visited")
CONST_MAPS = ("gt_obstacle", "gt_explorable")
RAGGED = {"planned_path": 2, "last_path": 3}  # rows of (x, y) / (x, y, heading)
MAX_ENTRIES = 128  # arrays in a recording (it writes about 50)
NAN_MEANS_NONE = ("reward", "value", "weights", "goal_xy", "predicted_pose")  # where absent
IMAGE_FORMATS = {"rgb_jpg": "jpeg", "depth_png": "png"}
MAX_UNPACKED_BYTES = 512 * limits.MIB  # all its arrays, decompressed


class _Bad(ValueError):
    """Raised inside the checks; `read_recording` turns it into one SessionError line."""


def _int(meta: dict, key: str, lo: int, hi: int) -> int:
    v = meta.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise _Bad(f"meta {key} must be an integer in [{lo}, {hi}]")
    return v


def _num(meta: dict, key: str, lo: float, hi: float) -> float:
    v = meta.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not lo <= v <= hi:
        raise _Bad(f"meta {key} must be a finite number in [{lo:g}, {hi:g}]")
    return float(v)


def _text(meta: dict, key: str) -> str:
    v = meta.get(key)
    if not isinstance(v, str) or len(v) > limits.MAX_NAME_CHARS:
        raise _Bad(f"meta {key} must be a name of at most {limits.MAX_NAME_CHARS} characters")
    return v


def _numbers(meta: dict, key: str, n: int, lo: float = -1e6, hi: float = 1e6) -> list:
    v = meta.get(key)
    if not isinstance(v, list) or len(v) != n or not all(
            not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
            and lo <= x <= hi for x in v):
        raise _Bad(f"meta {key} must be {n} finite numbers")
    return v


def check_meta(meta: Any) -> dict:
    """The meta dict, or _Bad naming the first key out of schema."""
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _Bad("not a lab recording")
    if meta.get("version") != VERSION:
        raise _Bad(f"a version {str(meta.get('version'))[:20]} recording; this lab reads "
                   f"{VERSION}")
    for key in ("scene", "agent"):
        _text(meta, key)
    _int(meta, "seed", 0, 2**63 - 1)
    _int(meta, "goals", 1, limits.MAX_GOALS)
    _int(meta, "frames", 1, limits.MAX_RECORDING_FRAMES)
    _int(meta, "max_steps", 0, limits.MAX_EPISODE_STEPS)
    _int(meta, "local_steps", 0, limits.MAX_EPISODE_STEPS)
    _int(meta, "curve_every", 0, limits.MAX_EPISODE_STEPS)
    _num(meta, "created", 0.0, 1e11)
    _num(meta, "resolution", 1e-3, 1.0)
    _num(meta, "explorable_m2", 0.0, 1e6)
    _numbers(meta, "scene_origin", 2)
    frame = _numbers(meta, "map_frame", 3)
    if not frame[2] > 0:
        raise _Bad("meta map_frame must have a positive side")
    side = limits.MAX_RECORDING_FRAME_SIDE
    h, w = _numbers(meta, "shape", 2, 1, 10**6)
    if not all(isinstance(x, int) for x in (h, w)) or h * w > limits.MAX_GRID_CELLS:
        raise _Bad(f"meta shape must be a grid of at most {limits.MAX_GRID_CELLS:,} cells")
    for key, required in (("obs_map_shape", True), ("predicted_shape", False)):
        if key in meta or required:
            dims = _numbers(meta, key, 3, 1, side)
            if not all(isinstance(x, int) for x in dims):
                raise _Bad(f"meta {key} must be 3 integers in [1, {side}]")
    fields = meta.get("tree_fields")
    if not isinstance(fields, list) or not set(fields) <= set(TREE_FIELDS) \
            or len(set(fields)) != len(fields):
        raise _Bad(f"meta tree_fields must name some of {', '.join(TREE_FIELDS)}")
    return meta


def _array(d: dict, key: str, shape: tuple, kinds: str) -> np.ndarray:
    """d[key] with `shape` (None = any length on that axis) and a dtype kind in `kinds`."""
    if key not in d:
        raise _Bad(f"it has no {key} array")
    a = d[key]
    ok = a.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, a.shape))
    if not ok:
        want = tuple("*" if s is None else s for s in shape)
        raise _Bad(f"{key} has shape {a.shape[:4]}, not {want}")
    if a.dtype.kind not in kinds:
        raise _Bad(f"{key} has dtype {a.dtype}")
    if a.dtype.kind == "f" and a.size:
        values = a[~np.isnan(a)] if key in NAN_MEANS_NONE else a
        if not np.all(np.isfinite(values)):
            raise _Bad(f"{key} holds infinite or NaN values")
    return a


def _offsets(d: dict, key: str, n: int, total: int) -> np.ndarray:
    off = _array(d, key, (n + 1,), "iu").astype(np.int64)
    if off[0] != 0 or off[-1] != total or np.any(np.diff(off) < 0):
        raise _Bad(f"{key} offsets do not fit")
    return off


def _check_images(d: dict, n: int) -> None:
    from lab.scenes.imageinfo import image_info
    from lab.scenes.scene import SceneError

    side = limits.MAX_RECORDING_FRAME_SIDE
    offs = {}
    for key in ("rgb_jpg", "depth_png"):
        raw = _array(d, key, (None,), "u")
        offs[key] = (raw, _offsets(d, key + "_off", n, raw.shape[0]))
    has = np.diff(offs["rgb_jpg"][1]) > 0
    if not np.array_equal(has, np.diff(offs["depth_png"][1]) > 0) or not has[0]:
        raise _Bad("its images do not pair up")
    frame = _array(d, "image_frame", (n,), "iu").astype(np.int64)
    if np.any(frame < 0) or np.any(frame > np.arange(n)) or not np.all(has[frame]):
        raise _Bad("image_frame points at frames without images")
    for key, (raw, off) in offs.items():
        for i in np.flatnonzero(has):
            data = raw[off[i]:off[i + 1]].tobytes()
            try:
                info = image_info(data, key)
            except SceneError as e:
                raise _Bad(f"frame {i}'s {key} is not an image ({e})") from None
            if info.format != IMAGE_FORMATS[key]:
                raise _Bad(f"frame {i}'s {key} is a {info.format} image")
            if not (1 <= info.width <= side and 1 <= info.height <= side):
                raise _Bad(f"frame {i}'s {key} is {info.width} x {info.height} pixels "
                           f"(at most {side} a side)")


def check_arrays(meta: dict, d: dict) -> None:
    """_Bad naming the first array that `Recording` could not index safely."""
    n, g2 = meta["frames"], meta["goals"] ** 2
    h, w = meta["shape"]
    nbits = (h * w + 7) // 8
    kind = _array(d, "kind", (n,), "iu")
    if not np.all(np.isin(kind, KINDS)):
        raise _Bad("kind holds unknown frame kinds")
    for key in ("decisions", "steps", "trajectory_len", "curve_len"):
        a = _array(d, key, (n,), "iu")
        if np.any(a < 0) or np.any(a > 10**9):
            raise _Bad(f"{key} holds negative or huge values")
    if np.any(np.diff(d["decisions"].astype(np.int64)) < 0):
        raise _Bad("decisions go backwards")
    for key in ("goal_cell", "agent_action"):
        a = _array(d, key, (n,), "i")
        if np.any(a < -1) or np.any(a >= g2):
            raise _Bad(f"{key} holds cells outside the {meta['goals']} x {meta['goals']} grid")
    for key in ("done", "hand_picked", "tree_has", "predicted_map_has", "goal_xy_has",
                "predicted_pose_has", "reward_has", "value_has", "weights_has",
                "valid_goals_has"):
        _array(d, key, (n,), "b")
    for key in ("coverage_m2", "coverage_ratio", "reward", "value"):
        _array(d, key, (n,), "f")
    for key, cols in (("pose", 3), ("sensor_pose", 3), ("goal_xy", 2), ("predicted_pose", 3)):
        _array(d, key, (n, cols), "f")
    _array(d, "weights", (n, g2), "f")
    _array(d, "valid_goals", (n, g2), "b")
    traj = _array(d, "trajectory", (None, 3), "f")
    curve = _array(d, "curve", (None,), "f")
    if (int(d["trajectory_len"].max()) > traj.shape[0]
            or int(d["curve_len"].max()) > curve.shape[0]):
        raise _Bad("trajectory or curve shorter than its frames")
    points = traj.shape[0]
    for key, cols in RAGGED.items():
        rows = _array(d, key, (None, cols), "f")
        _offsets(d, key + "_off", n, rows.shape[0])
        points += rows.shape[0]
    if points > limits.MAX_RECORDING_PATH_POINTS:
        raise _Bad(f"its paths hold {points:,} points (at most "
                   f"{limits.MAX_RECORDING_PATH_POINTS:,})")
    for key in LIVE_MAPS:
        _array(d, key + "_xor", (n, nbits), "u")
    for key in CONST_MAPS:
        _array(d, key, (nbits,), "u")
    _array(d, "obs_map_xor", (n, math.prod(meta["obs_map_shape"])), "u")
    _array(d, "predicted_map_xor", (n, math.prod(meta.get("predicted_shape", [0]))), "u")
    if d["predicted_map_has"].any() and "predicted_shape" not in meta:
        raise _Bad("predicted maps without a predicted_shape")
    _check_trees(meta, d, n)
    _check_images(d, n)


def _check_trees(meta: dict, d: dict, n: int) -> None:
    fields = meta["tree_fields"]
    if d["tree_has"].any() and not fields:
        raise _Bad("trees without tree fields")
    if not fields:
        return
    nodes = _array(d, "tree_" + fields[0], (None,), "iuf").shape[0]
    if nodes > limits.MAX_RECORDING_TREE_NODES:
        raise _Bad(f"its trees hold {nodes:,} nodes (at most "
                   f"{limits.MAX_RECORDING_TREE_NODES:,})")
    off = _offsets(d, "tree_off", n, nodes)
    for key in fields:
        _array(d, "tree_" + key, (nodes,), "iuf")
    sizes = np.diff(off)
    if np.any(sizes[~d["tree_has"]] != 0) or np.any(sizes[d["tree_has"]] < 1):
        raise _Bad("tree offsets do not match tree_has")
    local = np.arange(nodes) - np.repeat(off[:-1], sizes)  # each node's index in its tree
    if "parent" in fields:  # mctx adds nodes in order: a parent comes before its children
        parent = d["tree_parent"].astype(np.int64)
        if not np.all(np.where(local == 0, parent == -1, (parent >= 0) & (parent < local))):
            raise _Bad("a tree's parents are not nodes of that tree")
    if "action" in fields:
        action = d["tree_action"].astype(np.int64)
        if np.any(action < -1) or np.any(action >= meta["goals"] ** 2):
            raise _Bad("a tree's actions are not goal cells")
    if "depth" in fields:
        depth = d["tree_depth"].astype(np.int64)
        if np.any(depth < 0) or np.any(depth > local):
            raise _Bad("a tree's depths do not fit its nodes")


def read_recording(path: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """(meta, arrays) of the recording at `path`, fully checked; SessionError (one line,
    nothing kept) if it is missing, too large, corrupt, foreign or inconsistent."""
    path = Path(path)
    try:
        exists, size = path.is_file(), path.stat().st_size if path.is_file() else 0
    except OSError as e:
        raise SessionError(f"recording {shown_path(path)}: {e.strerror or e}") from None
    if not exists:
        raise SessionError(f"recording {shown_path(path)} does not exist")
    if size > limits.MAX_FILE_BYTES:
        raise SessionError(f"{path.name!r} is too large to be a lab recording")
    try:
        with open(path, "rb") as fp:
            data = read_npz(fp, path.name, _Bad, max_entries=MAX_ENTRIES,
                            max_member=limits.MAX_NPZ_MEMBER_BYTES,
                            max_total=MAX_UNPACKED_BYTES)
        raw = data.pop("meta", None)
        if raw is None or raw.dtype != np.uint8 or raw.ndim != 1 \
                or raw.size > limits.MAX_META_BYTES:
            raise _Bad("it has no readable meta")
        meta = check_meta(json.loads(raw.tobytes().decode("utf-8")))
        check_arrays(meta, data)
    except _Bad as e:
        raise SessionError(f"{path.name!r} is not a usable lab recording: {e}") from None
    except READ_ERRORS + (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise SessionError(f"{path.name!r} is not a readable lab recording "
                           f"({type(e).__name__})") from None
    return meta, data
