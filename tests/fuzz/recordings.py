"""Hostile recordings: a real recording, mutated, and the named cases that once got through.

``build(name, scratch)`` returns the call to time (run by `tests.fuzz.bounded` in a child
process): open the file as a `Recording`, and if it opens, show every frame and draw its
export scene, so that "opened" always means "fully playable". Cases named ``rec:<i>`` are
deterministic mutations of the seed recording; the others are REGRESSION's.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tests.fuzz import hostile as h

_SEED: dict[str, dict[str, np.ndarray]] = {}


class _TreeFrontier:
    """The frontier agent with a small random (well-formed) search tree on each decision, so
    the seed recording holds trees as NTS's do."""

    name = "frontier"

    def __init__(self) -> None:
        from lab.baselines import FrontierAgent

        self.inner, self.goals = FrontierAgent(goals=10), 10
        self.rng = np.random.default_rng(0)

    def reset(self, obs, info, seed=None):
        self.inner.reset(obs, info, seed)

    def act(self, obs, info):
        from lab.agent import TreeView

        d = self.inner.act(obs, info)
        n = 7
        parent = np.array([-1, 0, 0, 1, 1, 2, 3])
        tree = TreeView(parent=parent, action=np.array([-1, 3, 5, 7, 9, 11, 13]),
                        visits=self.rng.integers(1, 9, n), value=self.rng.random(n),
                        q=self.rng.random(n), prior=self.rng.random(n), reward=self.rng.random(n),
                        depth=np.array([0, 1, 1, 2, 2, 2, 3]))
        return dataclasses.replace(d, tree=tree)


def seed_arrays() -> dict[str, np.ndarray]:
    """The arrays of a real recording: studio, 150 steps, decisions with trees, teleops."""
    if "seed" not in _SEED:
        from lab.session import Session

        old = os.environ.get("LAB_HOME")
        with tempfile.TemporaryDirectory() as home:
            os.environ["LAB_HOME"] = home  # the episode's own recording goes here, not to LAB_HOME
            try:
                with Session("studio", agent=_TreeFrontier(), seed=0,
                             env_kwargs={"max_steps": 150}) as s:
                    s.set_recording(True)
                    for _ in range(3):
                        s.step()
                    for motion in ("left", "forward", "right"):
                        s.teleop(motion)
                    while not s.summary()["done"]:
                        s.step()
                    path = s.save_recording(Path(home) / "seed.npz")
                with np.load(path, allow_pickle=False) as z:
                    _SEED["seed"] = {k: z[k] for k in z.files}
            finally:
                if old is None:
                    os.environ.pop("LAB_HOME", None)
                else:
                    os.environ["LAB_HOME"] = old
    return {k: v.copy() for k, v in _SEED["seed"].items()}


def _meta(arrays: dict[str, np.ndarray]) -> dict:
    return json.loads(arrays["meta"].tobytes().decode())


def _with_meta(arrays: dict[str, np.ndarray], meta: dict) -> dict[str, np.ndarray]:
    return {**arrays, "meta": np.frombuffer(json.dumps(meta).encode(), np.uint8)}


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def play(path: Path) -> Callable[[], Any]:
    """Open, show every frame, draw the export scene (what the page and `lab export` do)."""
    def run():
        from lab.server.export import record_scene
        from lab.session.recording import Recording

        rec = Recording(path)
        for frame in range(rec.frames):
            rec.view(frame)
        record_scene(rec)
        return rec.summary()

    return run


def _file(scratch: Path, name: str, data: bytes) -> Path:
    path = scratch / name
    path.write_bytes(data)
    return path


# -- the named cases ------------------------------------------------------------------------
def _meta_case(**changes: Any) -> Callable[[Path], Callable[[], Any]]:
    def make(scratch: Path):
        a = seed_arrays()
        meta = _meta(a)
        for k, v in changes.items():
            if v is _DROP:
                meta.pop(k, None)
            else:
                meta[k] = v
        return play(_file(scratch, "m.npz", npz_bytes(_with_meta(a, meta))))
    return make


def _array_case(**changes: Any) -> Callable[[Path], Callable[[], Any]]:
    def make(scratch: Path):
        a = seed_arrays()
        for k, v in changes.items():
            if v is _DROP:
                a.pop(k)
            else:
                a[k] = v(a) if callable(v) else v
        return play(_file(scratch, "a.npz", npz_bytes(a)))
    return make


_DROP = object()


def _zero_member(scratch: Path) -> Callable[[], Any]:
    """About 2 MB on disk: the seed recording plus a 2 GiB member of deflated zeros."""
    a = seed_arrays()
    small = npz_bytes(a)
    header = np.lib.format.header_data_from_array_1_0(np.zeros(0, np.uint8))
    header["shape"] = (2 << 30,)
    hbuf = io.BytesIO()
    np.lib.format.write_array_header_1_0(hbuf, header)
    raw = h.deflate_zeros(hbuf.getvalue(), 2 << 30)
    with zipfile.ZipFile(io.BytesIO(small)) as src:
        entries = [{"name": i.filename, "data": zlib.compress(src.read(i.filename))[2:-4],
                    "crc": i.CRC, "size": i.file_size} for i in src.infolist()]
    entries.append({"name": "bomb.npy", "data": raw, "size": len(hbuf.getvalue()) + (2 << 30)})
    return play(_file(scratch, "bomb.npz", h.raw_zip(entries)))


def _image_bomb(key: str, side: int) -> Callable[[Path], Callable[[], Any]]:
    def make(scratch: Path):
        a = seed_arrays()
        off = a[key + "_off"]
        first = a[key][off[0]:off[1]]
        if key == "depth_png":
            idat = b"\x78\x9c\x03\x00\x00\x00\x00\x01"
            bomb = np.frombuffer(h.png_header(side, side, 8, 0, idat), np.uint8)
        else:  # a JPEG whose SOF0 declares side x side
            sof = (b"\xff\xc0\x00\x11\x08" + side.to_bytes(2, "big") * 2
                   + b"\x03\x01\x22\x00\x02\x11\x01\x03\x11\x01")
            bomb = np.frombuffer(b"\xff\xd8" + sof + bytes(first[2:]), np.uint8)
        a[key] = np.concatenate([bomb, a[key][off[1]:]])
        a[key + "_off"] = np.concatenate([[0], off[1:] - off[1] + len(bomb)]).astype(off.dtype)
        return play(_file(scratch, "img.npz", npz_bytes(a)))
    return make


def _many_frames(scratch: Path) -> Callable[[], Any]:
    """A million frames declared, every one-number-per-frame array that long."""
    a = seed_arrays()
    n, frames = 1_000_000, meta_frames(a)
    for k, v in list(a.items()):
        if k != "meta" and v.ndim == 1 and v.shape[0] == frames:
            a[k] = np.zeros(n, v.dtype)
    meta = _meta(a)
    meta["frames"] = n
    return play(_file(scratch, "long.npz", npz_bytes(_with_meta(a, meta))))


def meta_frames(a: dict[str, np.ndarray]) -> int:
    return int(_meta(a)["frames"])


def _long_path(scratch: Path) -> Callable[[], Any]:
    a = seed_arrays()
    n = 5_000_000
    a["last_path"] = np.zeros((n, 3))
    off = np.zeros(meta_frames(a) + 1, np.int64)
    off[-1] = n
    a["last_path_off"] = off
    return play(_file(scratch, "path.npz", npz_bytes(a)))


def _decisions_nan(a):
    return np.full(a["decisions"].shape, np.nan)


def _image_frame_out(a):
    return np.full(a["image_frame"].shape, 10**6, np.int32)


REGRESSION: dict[str, tuple[str, Callable[[Path], Callable[[], Any]]]] = {
    "rec_seed": ("accepted", lambda s: play(_file(s, "seed.npz", npz_bytes(seed_arrays())))),
    "rec_hostile_names": ("accepted", _meta_case(
        agent='<iframe srcdoc="<script>parent.pwned=1</script>">', scene="studio")),
    "rec_frames_inf": ("refused", _meta_case(frames=float("inf"))),
    "rec_frames_1e400": ("refused", _meta_case(frames=1e308 * 10)),
    "rec_shape_1e308": ("refused", _meta_case(shape=[1e308, 1e308])),
    "rec_shape_negative": ("refused", _meta_case(shape=[-5, 40])),
    "rec_obs_shape_negative": ("refused", _meta_case(obs_map_shape=[3, -1, 60])),
    "rec_no_scene": ("refused", _meta_case(scene=_DROP)),
    "rec_no_agent": ("refused", _meta_case(agent=_DROP)),
    "rec_no_seed": ("refused", _meta_case(seed=_DROP)),
    "rec_no_created": ("refused", _meta_case(created=_DROP)),
    "rec_goals_3000": ("refused", _meta_case(goals=3000)),
    "rec_goals_1500": ("refused", _meta_case(goals=1500)),
    "rec_bad_tree_fields": ("refused", _meta_case(tree_fields=["parent", "evil"])),
    "rec_agent_10000_chars": ("refused", _meta_case(agent="x" * 10000)),
    "rec_no_coverage_ratio": ("refused", _array_case(coverage_ratio=_DROP)),
    "rec_decisions_nan": ("refused", _array_case(decisions=_decisions_nan)),
    "rec_no_image_frame": ("refused", _array_case(image_frame=_DROP)),
    "rec_no_goal_xy_has": ("refused", _array_case(goal_xy_has=_DROP)),
    "rec_image_frame_out_of_range": ("refused", _array_case(image_frame=_image_frame_out)),
    "rec_tree_parent_out_of_range": ("refused", _array_case(
        tree_parent=lambda a: np.full(a["tree_parent"].shape, 10**6, a["tree_parent"].dtype))),
    "rec_zero_member_2gib": ("refused", _zero_member),
    "rec_depth_png_30000": ("refused", _image_bomb("depth_png", 30000)),
    "rec_rgb_jpg_20000": ("refused", _image_bomb("rgb_jpg", 20000)),
    "rec_1m_frames": ("refused", _many_frames),
    "rec_last_path_5m": ("refused", _long_path),
}


# -- mutation fuzzing -----------------------------------------------------------------------
EXTREMES = [0, -1, 1, 2**31 - 1, -(2**31), 2**63 - 1, 10**12]


def mutate_arrays(a: dict[str, np.ndarray], rng: np.random.Generator) -> dict[str, np.ndarray]:
    """1-3 edits of the arrays: scribble values, change a dtype or shape, drop an array, or
    rewrite one meta field."""
    keys = sorted(k for k in a if k != "meta")
    for _ in range(int(rng.integers(1, 4))):
        k = keys[int(rng.integers(len(keys)))]
        v = a[k]
        op = int(rng.integers(6))
        if op == 0 and v.size:
            flat = v.reshape(-1).copy()
            i = int(rng.integers(flat.size))
            flat[i] = np.array(EXTREMES[int(rng.integers(len(EXTREMES)))]).astype(v.dtype) \
                if v.dtype.kind in "iub" else rng.choice([np.nan, np.inf, -1e300, 1e6])
            a[k] = flat.reshape(v.shape)
        elif op == 1:
            a[k] = v.astype(rng.choice(["float32", "int64", "uint8", "bool"]))
        elif op == 2 and v.ndim and v.shape[0] > 1:
            a[k] = v[: int(rng.integers(v.shape[0]))]
        elif op == 3:
            a.pop(k)
            keys.remove(k)
        elif op == 4:
            a[k] = np.concatenate([v, v[:1]]) if v.ndim and v.shape[0] else v
        else:
            meta = _meta(a)
            key = sorted(meta)[int(rng.integers(len(meta)))]
            meta[key] = [None, -1, 10**9, "x", [], {}, 1e300, True][int(rng.integers(8))]
            a = _with_meta(a, meta)
    return a


def fuzz_names(count: int, start: int = 0) -> list[str]:
    return [f"rec:{start + i}" for i in range(count)]


def build(name: str, scratch: Path) -> Callable[[], Any]:
    if name.startswith("rec:"):
        i = int(name.split(":")[1])
        rng = np.random.default_rng([0x5EC, i])
        if rng.random() < 0.3:
            from tests.fuzz.cases import mutate_zip

            data = mutate_zip(npz_bytes(seed_arrays()), rng)
        else:
            data = npz_bytes(mutate_arrays(seed_arrays(), rng))
        return play(_file(scratch, "f.npz", data))
    return REGRESSION[name][1](scratch)
