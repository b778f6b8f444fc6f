"""Episode recordings: every frame of an episode as plain arrays in one npz file.

A frame is the state after a reset, a decision or a teleop motion. `Recorder` collects the
episode's keys of `Session.snapshot()` (see `lab.session.views.episode_view`) frame by frame;
`Recording` reads the file back and rebuilds any frame's view exactly (poses, coverage,
curve, paths, goals, weights, tree, the obstacle / explored / visited and observation maps),
except for two display-only things that would not fit 10 MB otherwise:
  - the first-person images: JPEG (RGB) and 8-bit PNG (depth, 0-10 m); past `IMAGE_BUDGET`
    only every `THIN_STRIDE`-th frame's (the nearest earlier image stands in);
  - the SLAM head's predicted map: 8 bits per probability (error <= 1/510, the colour
    display's own precision); past `PREDICTED_BUDGET` only every `PREDICTED_STRIDE`-th.

Storage, all numpy arrays (``np.load(allow_pickle=False)`` reads them; no object arrays):
  - per frame [F]: kind, decisions, steps, done, coverage, poses, goal, agent action, ...;
  - growing things once: the final trajectory and curve, with each frame's length;
  - ragged things concatenated with offsets [F + 1]: paths, trees, image bytes;
  - maps as XOR differences to the previous frame, bit-packed (they change little per frame),
    so the file is zlib-compressed to a few MB for a 1000-step episode.
Files are written atomically (a temp file, then a rename).
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from lab.session.agents import canonical_name
from lab.session.errors import SessionError
from lab.session.recording_format import CONST_MAPS, FORMAT, LIVE_MAPS, VERSION, read_recording
from lab.session.views import TREE_FIELDS

KIND_RESET, KIND_DECISION, KIND_TELEOP = 0, 1, 2
KINDS = {"reset": KIND_RESET, "decision": KIND_DECISION, "teleop": KIND_TELEOP}
IMAGE_BUDGET = 3 * 2**20  # bytes of first-person images kept at every frame...
THIN_STRIDE = 8  # ...then only every 8th frame's
PREDICTED_BUDGET = 6 * 2**20  # raw bytes of 8-bit predicted maps kept at every frame...
PREDICTED_STRIDE = 25  # ...then every 25th frame's (the last one kept stands in between)
DEPTH_MAX_M = 10.0


def recordings_dir() -> Path:
    from lab.paths import lab_home

    return lab_home() / "recordings"


def recording_name(scene: str, seed: int, agent: str, when: float | None = None) -> str:
    """``<scene>-<seed>-<agent>-<time>.npz`` with file-safe parts."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(when))

    def safe(s):
        return "".join(c if c.isalnum() or c in "._-" else "_" for c in str(s)) or "x"

    return f"{safe(scene)}-{int(seed)}-{safe(agent)}-{stamp}.npz"


class Recorder:
    """Collects one episode's frames; `save` writes them. Not thread-safe: the owner's lock
    guards it (a `Session` or a race lane)."""

    def __init__(self, view: dict, agent: str):
        """``view``: the episode view right after the reset (frame 0)."""
        self.agent = agent
        self.meta = {
            "format": FORMAT,
            "version": VERSION,
            "scene": view["scene"],
            "seed": int(view["seed"]),
            "agent": agent,
            "goals": int(view["goals"]),
            "scene_origin": list(view["scene_origin"]),
            "resolution": view["resolution"],
            "explorable_m2": view["explorable_m2"],
            "map_frame": list(view["map_frame"]),
            "max_steps": int(view.get("max_steps", 0)),
            "local_steps": int(view.get("local_steps", 0)),
            "curve_every": int(view.get("curve_every", 0)),
            "created": time.time(),
        }
        self.shape = view["map_explored"].shape
        self.const = {name: np.packbits(view[name].ravel()) for name in CONST_MAPS}
        self.frames: list[dict] = []
        self._prev: dict[str, np.ndarray] = {}
        self._image_bytes = 0
        self._pred_bytes = 0
        self.saved: Path | None = None  # the last file written...
        self.saved_frames = 0  # ...holding this many frames
        self.add(view, "reset")

    @property
    def decisions(self) -> int:
        return int(self.frames[-1]["decisions"]) if self.frames else 0

    def add(self, view: dict, kind: str) -> None:
        """Append the frame ``view`` reached by a ``kind`` ("reset", "decision", "teleop")."""
        i = len(self.frames)
        tree = view["tree"]
        f: dict[str, Any] = {
            "kind": KINDS[kind],
            "decisions": view["decisions"],
            "steps": view["steps"],
            "done": view["done"],
            "coverage_m2": view["coverage_m2"],
            "coverage_ratio": view["coverage_ratio"],
            "pose": view["pose"],
            "sensor_pose": view["sensor_pose"],
            "trajectory": view["trajectory"],
            "curve": view["curve"],
            "goal_cell": -1 if view["goal_cell"] is None else view["goal_cell"],
            "goal_xy": view["goal_xy"],
            "planned_path": view["planned_path"],
            "last_path": view["last_path"],
            "agent_action": -1 if view["agent_action"] is None else view["agent_action"],
            "hand_picked": view["hand_picked"],
            "reward": view["reward"],
            "value": view["value"],
            "weights": view["weights"],
            "valid_goals": view["valid_goals"],
            "tree": tree,
            "predicted_pose": view["predicted_pose"],
            "predicted_has": view["predicted_map"] is not None,
        }
        pred = view["predicted_map"]
        if pred is not None:
            if self.meta.setdefault("predicted_shape", list(pred.shape)) != list(pred.shape):
                raise SessionError(
                    f"predicted maps of different shapes in one episode: {pred.shape}"
                )
            # 8 bits, the display's precision: exact float32 maps would take ~0.4 MB a decision
            cur = np.round(np.clip(pred, 0, 1) * 255).astype(np.uint8).ravel()
            if self._pred_bytes >= PREDICTED_BUDGET and i % PREDICTED_STRIDE:
                cur = self._prev.get("predicted_map", cur)  # thinned: keep the last one kept
            elif not np.array_equal(cur, self._prev.get("predicted_map")):
                self._pred_bytes += cur.size
            f["predicted_map"] = cur ^ self._prev.get("predicted_map", 0)
            self._prev["predicted_map"] = cur
        else:
            prev = self._prev.pop("predicted_map", None)
            f["predicted_map"] = prev  # XOR with itself: back to zeros (None: nothing yet)
        for name in LIVE_MAPS:
            bits = np.packbits(view[name].ravel())
            f[name] = bits ^ self._prev.get(name, 0)
            self._prev[name] = bits
        obs_map = view["obs_map"]
        self.meta["obs_map_shape"] = list(obs_map.shape)
        cur = obs_map.astype(np.uint8).ravel()
        f["obs_map"] = cur ^ self._prev.get("obs_map", 0)
        self._prev["obs_map"] = cur
        if self._image_bytes < IMAGE_BUDGET or i % THIN_STRIDE == 0:
            rgb, depth = encode_images(view["rgb"], view["depth"])
            f["rgb_jpg"], f["depth_png"] = rgb, depth
            self._image_bytes += rgb.size + depth.size
        self.frames.append(f)

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything as named plain arrays (what `save` writes)."""
        fr = self.frames
        n = len(fr)
        out: dict[str, np.ndarray] = {
            "kind": np.array([f["kind"] for f in fr], np.int8),
            "decisions": np.array([f["decisions"] for f in fr], np.int32),
            "steps": np.array([f["steps"] for f in fr], np.int32),
            "done": np.array([f["done"] for f in fr], bool),
            "coverage_m2": np.array([f["coverage_m2"] for f in fr], np.float64),
            "coverage_ratio": np.array([f["coverage_ratio"] for f in fr], np.float64),
            "pose": np.stack([f["pose"] for f in fr]).astype(np.float64),
            "sensor_pose": np.stack([f["sensor_pose"] for f in fr]).astype(np.float64),
            "trajectory": fr[-1]["trajectory"].astype(np.float64),
            "trajectory_len": np.array([len(f["trajectory"]) for f in fr], np.int32),
            "curve": fr[-1]["curve"].astype(np.float64),
            "curve_len": np.array([len(f["curve"]) for f in fr], np.int32),
            "goal_cell": np.array([f["goal_cell"] for f in fr], np.int32),
            "agent_action": np.array([f["agent_action"] for f in fr], np.int32),
            "hand_picked": np.array([f["hand_picked"] for f in fr], bool),
        }
        for name, width in (("goal_xy", 2), ("predicted_pose", 3)):
            out[name], out[name + "_has"] = _optional_rows([f[name] for f in fr], width)
        for name in ("reward", "value"):
            vals = [f[name] for f in fr]
            out[name] = np.array([np.nan if v is None else v for v in vals], np.float64)
            out[name + "_has"] = np.array([v is not None for v in vals], bool)
        g2 = self.meta["goals"] ** 2
        out["weights"], out["weights_has"] = _optional_rows([f["weights"] for f in fr], g2)
        valid, out["valid_goals_has"] = _optional_rows(
            [None if f["valid_goals"] is None else f["valid_goals"].astype(float) for f in fr], g2
        )
        out["valid_goals"] = valid > 0.5
        for name, width in (("planned_path", 2), ("last_path", 3)):
            out[name], out[name + "_off"] = _ragged([f[name].reshape(-1, width) for f in fr])
        for name in LIVE_MAPS:
            out[name + "_xor"] = np.stack([f[name] for f in fr])
        out["obs_map_xor"] = np.stack([f["obs_map"] for f in fr])
        for name in CONST_MAPS:
            out[name] = self.const[name]
        out["predicted_map_has"] = np.array([f["predicted_has"] for f in fr], bool)
        size = int(np.prod(self.meta.get("predicted_shape", [0])))
        zero = np.zeros(size, np.uint8)
        out["predicted_map_xor"] = np.stack(
            [zero if f["predicted_map"] is None else f["predicted_map"] for f in fr]
        )
        trees = [f["tree"] for f in fr]
        out["tree_has"] = np.array([t is not None for t in trees], bool)
        fields = [k for k in TREE_FIELDS if any(t is not None and k in t for t in trees)]
        for k in fields:
            parts = [np.zeros(0) if t is None else np.asarray(t[k]) for t in trees]
            dtype = next(np.asarray(t[k]).dtype for t in trees if t is not None and k in t)
            out["tree_" + k], out["tree_off"] = _ragged([p.astype(dtype) for p in parts])
        has_img = [("rgb_jpg" in f) for f in fr]
        out["image_frame"] = np.maximum.accumulate(np.where(has_img, np.arange(n), 0)).astype(
            np.int32
        )
        for name in ("rgb_jpg", "depth_png"):
            out[name], out[name + "_off"] = _ragged(
                [f.get(name, np.zeros(0, np.uint8)) for f in fr]
            )
        meta = dict(self.meta, tree_fields=fields, frames=n, shape=list(self.shape))
        out["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), np.uint8)
        return out

    def save(self, path: str | Path | None = None) -> Path:
        """Write the recording (atomically); default path under `recordings_dir()`."""
        if path is None:
            path = recordings_dir() / recording_name(
                self.meta["scene"], self.meta["seed"], self.agent
            )
        path = Path(path)
        if path.suffix != ".npz":
            raise SessionError(f"a recording is an .npz file, not {path.name!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = self.arrays()
        fd, tmp = tempfile.mkstemp(prefix=".rec-", suffix=".npz", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez_compressed(fh, **arrays)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        self.saved, self.saved_frames = path, len(self.frames)
        return path


class Recording:
    """A recording file read back; `view(frame)` rebuilds that frame's episode view."""

    def __init__(self, path: str | Path):
        """SessionError (one line) if the file is missing, corrupt, not a lab recording, or
        not one whose every frame can be shown (`lab.session.recording_format`)."""
        self.path = Path(path)
        self.meta, self.data = read_recording(self.path)
        self._cache: tuple[int, dict[str, np.ndarray]] | None = None

    # -- reading -----------------------------------------------------------------------------
    @property
    def frames(self) -> int:
        return int(self.meta["frames"])

    @property
    def decisions(self) -> int:
        return int(self.data["decisions"][-1])

    def frame_of_decision(self, decision: int) -> int:
        """The frame right after decision ``decision`` (0: the reset)."""
        d = self.data
        hits = np.flatnonzero((d["decisions"] == decision) & (d["kind"] != KIND_TELEOP))
        if hits.size == 0:
            raise SessionError(
                f"decision {decision} is not in this recording (0..{self.decisions})"
            )
        return int(hits[0])

    def summary(self) -> dict:
        d = self.data
        return {
            "path": str(self.path),
            "scene": self.meta["scene"],
            "seed": self.meta["seed"],
            "agent": canonical_name(self.meta["agent"]),
            "frames": self.frames,
            "decisions": self.decisions,
            "steps": int(d["steps"][-1]),
            "coverage_m2": float(d["coverage_m2"][-1]),
            "coverage_ratio": float(d["coverage_ratio"][-1]),
            "created": self.meta["created"],
        }

    def _maps(self, i: int) -> dict[str, np.ndarray]:
        # XOR of the differences up to frame i; cached so that playing forward is cheap.
        d = self.data
        start, acc = (0, None) if self._cache is None or self._cache[0] > i else self._cache
        if acc is None:
            acc = {
                k: np.zeros_like(d[k + "_xor"][0]) for k in (*LIVE_MAPS, "obs_map", "predicted_map")
            }
            first = 0
        else:
            acc = {k: v.copy() for k, v in acc.items()}
            first = start + 1
        for j in range(first, i + 1):
            for k in acc:
                acc[k] ^= d[k + "_xor"][j]
        self._cache = (i, acc)
        return acc

    def view(self, frame: int) -> dict:
        """Frame ``frame``'s episode view: the keys of `lab.session.views.episode_view`."""
        if not 0 <= frame < self.frames:
            raise SessionError(f"frame {frame} is outside the recording (0..{self.frames - 1})")
        d, m, i = self.data, self.meta, frame
        h, w = m["shape"]

        def unpack(bits):
            return np.unpackbits(bits, count=h * w).reshape(h, w).astype(bool)

        maps = self._maps(i)
        rgb, depth = self._images(int(d["image_frame"][i]))
        tree = None
        if d["tree_has"][i]:
            a, b = d["tree_off"][i], d["tree_off"][i + 1]
            tree = {k: d["tree_" + k][a:b].copy() for k in m["tree_fields"]}
        view = {
            "scene": m["scene"],
            "seed": m["seed"],
            "decisions": int(d["decisions"][i]),
            "steps": int(d["steps"][i]),
            "done": bool(d["done"][i]),
            "coverage_m2": float(d["coverage_m2"][i]),
            "coverage_ratio": float(d["coverage_ratio"][i]),
            "goals": m["goals"],
            "max_steps": m["max_steps"],
            "local_steps": m["local_steps"],
            "curve_every": m["curve_every"],
            "scene_origin": tuple(m["scene_origin"]),
            "resolution": m["resolution"],
            "explorable_m2": m["explorable_m2"],
            "pose": d["pose"][i].copy(),
            "sensor_pose": d["sensor_pose"][i].copy(),
            "trajectory": d["trajectory"][: d["trajectory_len"][i]].copy(),
            "rgb": rgb,
            "depth": depth,
            "obs_map": maps["obs_map"].reshape(m["obs_map_shape"]).copy(),
            "map_frame": tuple(m["map_frame"]),
            "curve": d["curve"][: d["curve_len"][i]].copy(),
            "goal_cell": None if d["goal_cell"][i] < 0 else int(d["goal_cell"][i]),
            "goal_xy": d["goal_xy"][i].copy() if d["goal_xy_has"][i] else None,
            "planned_path": _ragged_row(d, "planned_path", i),
            "last_path": _ragged_row(d, "last_path", i),
            "agent_action": None if d["agent_action"][i] < 0 else int(d["agent_action"][i]),
            "hand_picked": bool(d["hand_picked"][i]),
            "reward": float(d["reward"][i]) if d["reward_has"][i] else None,
            "value": float(d["value"][i]) if d["value_has"][i] else None,
            "weights": d["weights"][i].copy() if d["weights_has"][i] else None,
            "valid_goals": d["valid_goals"][i].copy() if d["valid_goals_has"][i] else None,
            "tree": tree,
            "predicted_map": _predicted(maps["predicted_map"], m)
            if d["predicted_map_has"][i]
            else None,
            "predicted_pose": d["predicted_pose"][i].copy() if d["predicted_pose_has"][i] else None,
        }
        for k in CONST_MAPS:
            view[k] = unpack(d[k])
        for k in LIVE_MAPS:
            view[k] = unpack(maps[k])
        return view

    def _images(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        a, b = d["rgb_jpg_off"][i], d["rgb_jpg_off"][i + 1]
        c, e = d["depth_png_off"][i], d["depth_png_off"][i + 1]
        return decode_images(d["rgb_jpg"][a:b], d["depth_png"][c:e])


def _predicted(q: np.ndarray, meta: dict) -> np.ndarray:
    return (q.astype(np.float32) / 255).reshape(meta["predicted_shape"])


def encode_images(rgb: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``rgb [S, S, 3] uint8``, ``depth [S, S]`` metres -> (JPEG bytes, 8-bit PNG bytes)."""
    ok1, jpg = cv2.imencode(
        ".jpg", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 85]
    )
    d8 = np.clip(np.round(np.asarray(depth) / DEPTH_MAX_M * 255), 0, 255).astype(np.uint8)
    ok2, png = cv2.imencode(".png", d8)
    if not (ok1 and ok2):
        raise SessionError("cannot encode the first-person frames")
    return jpg.ravel(), png.ravel()


def decode_images(jpg: np.ndarray, png: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rgb = cv2.imdecode(np.asarray(jpg, np.uint8), cv2.IMREAD_COLOR)
    d8 = cv2.imdecode(np.asarray(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    if rgb is None or d8 is None:
        raise SessionError("a first-person frame in the recording is damaged")
    return rgb[..., ::-1].copy(), d8.astype(np.float32) * (DEPTH_MAX_M / 255)


def list_recordings(folder: str | Path | None = None) -> list[dict]:
    """Rows (path, name, size_mb, modified) of the ``.npz`` files under ``folder``, newest first.

    Only the file system is read: a row is no promise that the file is a valid recording.
    """
    folder = recordings_dir() if folder is None else Path(folder)
    if not folder.is_dir():
        return []
    files = [p for p in folder.glob("*.npz") if p.is_file() and not p.name.startswith(".")]
    files.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    return [
        {
            "path": str(p),
            "name": p.name,
            "size_mb": round(p.stat().st_size / 2**20, 3),
            "modified": p.stat().st_mtime,
        }
        for p in files
    ]


def _optional_rows(rows: list[Any], width: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows that may be None -> ``[F, width] float64`` (NaN where None) and ``[F] bool``."""
    out = np.full((len(rows), width), np.nan)
    has = np.zeros(len(rows), bool)
    for i, r in enumerate(rows):
        if r is not None:
            out[i] = np.asarray(r, np.float64).reshape(width)
            has[i] = True
    return out, has


def _ragged(parts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate along axis 0; offsets ``[F + 1]`` give each part's rows."""
    off = np.zeros(len(parts) + 1, np.int64)
    off[1:] = np.cumsum([p.shape[0] for p in parts])
    return np.concatenate(parts, axis=0), off


def _ragged_row(d: dict, name: str, i: int) -> np.ndarray:
    a, b = d[name + "_off"][i], d[name + "_off"][i + 1]
    return d[name][a:b].copy()
