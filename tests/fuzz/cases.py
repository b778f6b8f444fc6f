"""Named cases for `tests.fuzz.bounded`: the hostile inputs and mutated seeds.

``build(name, scratch)`` makes the case's input (files go under `scratch`) and returns the
call to time. Regression cases are listed in REGRESSION with the outcome they must have
("refused" or "any": accepted or refused); fuzz cases are named ``fuzz:<seed>:<i>`` and
are a deterministic mutation of the seed (numpy RNG seeded by the name).
"""

from __future__ import annotations

import io
import json
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tests.fuzz import hostile as h

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "lab" / "assets" / "checkpoints" / "nts4.ckpt"
LSE_PGM = REPO / "tests" / "data" / "lse_arena.pgm"


# -- targets --------------------------------------------------------------------------------
def upload(filename: str, data: bytes) -> Callable[[], Any]:
    from lab.scenes import import_scene_bytes

    return lambda: import_scene_bytes(filename, data, save=False)


def file_import(path: Path) -> Callable[[], Any]:
    from lab.scenes import import_scene

    return lambda: import_scene(path, save=False)


def saved(path: Path) -> Callable[[], Any]:
    from lab.scenes import read_scene

    return lambda: read_scene(path)


def ckpt(path: Path) -> Callable[[], Any]:
    from lab.agent import load_checkpoint

    return lambda: load_checkpoint(path)


def nts(path: Path) -> Callable[[], Any]:
    from lab.nts import load_nts

    return lambda: load_nts(path)


def yaml_first(data: bytes) -> Callable[[], Any]:
    from lab.scenes.rosmap import map_image_name

    return lambda: map_image_name(data, "map.yaml")


def _write(scratch: Path, name: str, data: bytes) -> Path:
    path = scratch / name
    path.write_bytes(data)
    return path


# -- checkpoints ------------------------------------------------------------------------------
def read_ckpt(path: Path = SHIPPED) -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(str(arrays.pop("__meta__"))), arrays


def write_ckpt(meta: dict, arrays: dict[str, np.ndarray], fix_shapes: bool = True) -> bytes:
    """A checkpoint file's bytes; with `fix_shapes` the metadata describes the arrays."""
    if fix_shapes:
        meta = dict(meta, shapes={k: [list(v.shape), v.dtype.str] for k, v in arrays.items()})
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(json.dumps(meta)), **arrays)
    return buf.getvalue()


def ckpt_cast(dtype: str) -> bytes:
    meta, arrays = read_ckpt()
    return write_ckpt(meta, {k: v.astype(dtype) if k.startswith("p/") else v
                             for k, v in arrays.items()})


def ckpt_config(**changes: Any) -> bytes:
    meta, arrays = read_ckpt()
    meta["config"]["nts"].update(changes)
    return write_ckpt(meta, arrays)


def ckpt_big_member(gib: float = 4.5) -> bytes:
    """About 5 MB: a checkpoint whose one parameter is `gib` GiB of deflated zeros."""
    n = int(gib * (1 << 30)) // 4
    head = h.npy_header((n,), "<f4")
    meta = {"format_version": 1, "config": {}, "counters": {}, "opt_structure": "",
            "num_opt_leaves": 0, "shapes": {"p/m\nw": [[n], "<f4"]}}
    member = io.BytesIO()
    np.lib.format.write_array(member, np.array(json.dumps(meta)))
    raw = member.getvalue()
    return h.raw_zip([{"name": "__meta__.npy", "data": raw, "method": 0, "size": len(raw),
                       "crc": zlib.crc32(raw)},
                      {"name": "p/m\nw.npy", "data": h.deflate_zeros(head, 4 * n),
                       "size": len(head) + 4 * n}])


def ckpt_meta_text(text: str) -> bytes:
    member = io.BytesIO()
    np.lib.format.write_array(member, np.array(text))
    raw = member.getvalue()
    return h.raw_zip([{"name": "__meta__.npy", "data": raw, "method": 0, "size": len(raw),
                       "crc": zlib.crc32(raw)}])


def corrupt_deflate(data: bytes) -> bytes:
    """A zip (scene npz or checkpoint) recompressed with deflate, then its data scribbled on."""
    src = __import__("zipfile").ZipFile(io.BytesIO(data))
    entries = []
    for info in src.infolist():
        raw = src.read(info)
        co = zlib.compressobj(6, zlib.DEFLATED, -15)
        packed = bytearray(co.compress(raw) + co.flush())
        packed[len(packed) // 3: len(packed) // 3 + 8] = b"\xff" * 8
        entries.append({"name": info.filename, "data": bytes(packed), "size": len(raw),
                        "crc": zlib.crc32(raw)})
    return h.raw_zip(entries)


# -- the regression cases -----------------------------------------------------------------------
def _zip_yaml(yaml_text: bytes) -> bytes:
    return h.zip_of({"map.yaml": yaml_text, "map.pgm": h.encode(h.plan_image(), ".pgm")})


def _regression() -> dict[str, tuple[str, Callable[[Path], Callable[[], Any]]]]:
    dotdot = "../" * 12 + str(LSE_PGM).lstrip("/")
    return {
        # hangs
        "yaml_laughs_mode": ("refused", lambda s: upload(
            "m.zip", _zip_yaml(h.yaml_laughs("mode")))),
        "yaml_laughs_origin": ("refused", lambda s: upload(
            "m.zip", _zip_yaml(h.yaml_laughs("origin")))),
        "yaml_laughs_file": ("refused", lambda s: file_import(
            _write(s, "m.yaml", h.yaml_laughs("mode")))),
        # reads outside the upload
        "zip_image_absolute": ("refused", lambda s: upload(
            "m.zip", h.zip_of({"m.yaml": h.ros_yaml(str(LSE_PGM))}))),
        "zip_image_dotdot": ("refused", lambda s: upload(
            "m.zip", h.zip_of({"m.yaml": h.ros_yaml(dotdot)}))),
        "yaml_first_absolute": ("refused", lambda s: yaml_first(h.ros_yaml(str(LSE_PGM)))),
        "yaml_first_dotdot": ("refused", lambda s: yaml_first(h.ros_yaml(dotdot))),
        # memory
        "png_24000_rgba16": ("refused", lambda s: upload("bomb.png", h.png_bomb())),
        "npz_grid_20000": ("refused", lambda s: upload("big.npz", h.npz_big_grid())),
        "npz_grid_20000_saved": ("refused", lambda s: saved(
            _write(s, "big.npz", h.npz_big_grid()))),
        "obj_room_49_9m": ("any", lambda s: upload("wide.obj", h.room_obj(49.9, 49.9))),
        "obj_vertex_z_1e12": ("refused", lambda s: upload("far.obj", h.room_obj(far_z=1e12))),
        "ckpt_member_4_5gib": ("refused", lambda s: ckpt(_write(s, "big.ckpt", ckpt_big_member()))),
        "ckpt_num_simulations_1e9": ("refused", lambda s: nts(
            _write(s, "sims.ckpt", ckpt_config(num_simulations=1e9)))),
        "ckpt_num_simulations_5000": ("refused", lambda s: nts(
            _write(s, "sims.ckpt", ckpt_config(num_simulations=5000)))),
        "zip_entry_1000b_holds_1gib": ("refused", lambda s: upload("liar.zip", h.zip_liar())),
        "obj_5m_faces": ("refused", lambda s: upload("huge.obj", h.obj_faces(5_000_000))),
        "obj_polygon_3m_corners": ("refused", lambda s: upload(
            "poly.obj", h.obj_polygon(3_000_000))),
        # wrong exception types
        "zlib_saved_scene": ("refused", lambda s: saved(
            _write(s, "z.npz", corrupt_deflate(h.scene_npz())))),
        "zlib_checkpoint": ("refused", lambda s: ckpt(
            _write(s, "z.ckpt", corrupt_deflate(SHIPPED.read_bytes())))),
        "cv2_png_garbage": ("refused", lambda s: upload(
            "g.png", h.png_header(200, 200, 8, 0, b"\x78\x9cgarbage"))),
        "yaml_5000_digits": ("refused", lambda s: upload("m.zip", _zip_yaml(h.yaml_big_int()))),
        "yaml_3000_deep": ("refused", lambda s: upload("m.zip", _zip_yaml(h.yaml_deep_list()))),
        "yaml_first_5000_digits": ("refused", lambda s: yaml_first(h.yaml_big_int())),
        "yaml_first_3000_deep": ("refused", lambda s: yaml_first(h.yaml_deep_list())),
        "name_too_long_load": ("refused", lambda s: _load_scene("x" * 10000)),
        "name_too_long_import": ("refused", lambda s: file_import(
            Path("/tmp/" + "x" * 5000 + ".png"))),
        "generated_5000_digits": ("refused", lambda s: _load_scene("train-" + "9" * 5000)),
        "zip_file_and_folder": ("refused", lambda s: upload(
            "fe.zip", h.zip_of({"a": b"x", "a/m.yaml": h.ros_yaml()}))),
        "zip_duplicate_entry": ("refused", lambda s: upload("dup.zip", h.raw_zip(
            [{"name": "m.yaml", "data": b"x", "method": 0},
             {"name": "m.yaml", "data": b"y", "method": 0}]))),
        "zip_method_9": ("refused", lambda s: upload("m9.zip", h.zip_entry(method=9))),
        "zip_method_99": ("refused", lambda s: upload("m99.zip", h.zip_entry(method=99))),
        "zip_encrypted": ("refused", lambda s: upload("enc.zip", h.zip_entry(flags=1))),
        "zip_symlink": ("refused", lambda s: upload("ln.zip", h.zip_symlink())),
        "zip_5000_entries": ("refused", lambda s: upload("many.zip", h.raw_zip(
            [{"name": f"{i}.txt", "data": b"", "method": 0} for i in range(5000)]))),
        "zip_zip64_entry_count": ("refused", lambda s: upload(
            "z64.zip", h.zip_entry()[:-14] + b"\xff\xff\xff\xff" + h.zip_entry()[-10:])),
        "ckpt_float16": ("refused", lambda s: nts(_write(s, "f16.ckpt", ckpt_cast("float16")))),
        "ckpt_int64": ("refused", lambda s: nts(_write(s, "i64.ckpt", ckpt_cast("int64")))),
        "ckpt_complex64": ("refused", lambda s: nts(_write(s, "c64.ckpt", ckpt_cast("complex64")))),
        "ckpt_meta_3000_deep": ("refused", lambda s: ckpt(_write(s, "d.ckpt", ckpt_meta_text(
            "[" * 3000 + "]" * 3000)))),
        "ckpt_meta_5000_digits": ("refused", lambda s: ckpt(_write(s, "n.ckpt", ckpt_meta_text(
            '{"format_version": ' + "1" * 5000 + "}")))),
        # a real feature
        "glb_textured_64": ("accepted", lambda s: upload("tex.glb", h.textured_glb(64))),
    }


def _load_scene(ref: str) -> Callable[[], Any]:
    from lab.scenes import load_scene

    return lambda: load_scene(ref)


REGRESSION = {name: expect for name, (expect, _) in _regression().items()}


# -- mutation fuzzing -------------------------------------------------------------------------
SEEDS: dict[str, Callable[[], tuple[str, bytes]]] = {
    "png": lambda: ("plan.png", h.encode(h.plan_image())),
    "jpg": lambda: ("plan.jpg", h.encode(h.plan_image(), ".jpg")),
    "bmp": lambda: ("plan.bmp", h.encode(h.plan_image(), ".bmp")),
    "pgm": lambda: ("plan.pgm", h.encode(h.plan_image(), ".pgm")),
    "roszip": lambda: ("map.zip", h.ros_zip()),
    "yaml": lambda: ("map.yaml", h.ros_yaml()),
    "obj": lambda: ("room.obj", h.room_obj()),
    "glb": lambda: ("tex.glb", h.textured_glb(16)),
    "ply": lambda: ("room.ply", h.room_mesh_as("ply")),
    "stl": lambda: ("room.stl", h.room_mesh_as("stl")),
    "stl_ascii": lambda: ("room.stl", h.room_mesh_as("stl_ascii")),
    "gltf": lambda: ("room.gltf", h.room_mesh_as("gltf")),
    "npz": lambda: ("studio.npz", h.scene_npz()),
    "ckpt": lambda: ("agent.ckpt", SHIPPED.read_bytes()),
}
_INTERESTING = [0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF]
_TEXT_TOKENS = [b"&a ", b"*a", b"[" * 64, b"9" * 400, b"-1", b"1e308", b"nan", b"/etc/passwd",
                b"../", b"\x00", b"\n", b" 1 2 3" * 50, b"f 1 2 3\n" * 20, b"v 1e12 0 0\n"]


def mutate(data: bytes, rng: np.random.Generator, text: bool) -> bytes:
    """1-4 random edits: flip bytes, write an extreme integer, truncate, duplicate, splice a
    token (text seeds)."""
    buf = bytearray(data)
    for _ in range(int(rng.integers(1, 5))):
        op = int(rng.integers(0, 6 if text else 5))
        at = int(rng.integers(0, max(len(buf), 1)))
        if op == 0:
            for _ in range(int(rng.integers(1, 9))):
                buf[int(rng.integers(0, len(buf)))] ^= 1 << int(rng.integers(0, 8))
        elif op == 1:
            value = _INTERESTING[int(rng.integers(0, len(_INTERESTING)))]
            width = int(rng.choice([1, 2, 4]))
            buf[at:at + width] = (value & ((1 << 8 * width) - 1)).to_bytes(
                width, str(rng.choice(["little", "big"]))
            )
        elif op == 2:
            buf = buf[:at]
        elif op == 3:
            n = int(rng.integers(1, 256))
            buf[at:at] = buf[at:at + n] * int(rng.integers(1, 16))
        elif op == 4:
            buf[at:at + int(rng.integers(1, 64))] = rng.integers(
                0, 256, int(rng.integers(1, 64)), np.uint8
            ).tobytes()
        else:
            buf[at:at] = _TEXT_TOKENS[int(rng.integers(0, len(_TEXT_TOKENS)))]
        if not buf:
            break
    return bytes(buf)


def mutate_zip(data: bytes, rng: np.random.Generator) -> bytes:
    """Mutate the entries of a zip (then re-zip), or its structure (raw bytes)."""
    import zipfile

    if rng.random() < 0.5:
        return mutate(data, rng, text=False)
    src = zipfile.ZipFile(io.BytesIO(data))
    members = {i.filename: src.read(i) for i in src.infolist()}
    key = list(members)[int(rng.integers(0, len(members)))]
    members[key] = mutate(members[key], rng, text=key.endswith((".yaml", ".json")))
    if rng.random() < 0.2:
        members[
            str(rng.choice(["../x.yaml", "/abs.pgm", "a\\b.pgm", "m.yaml/x", "C:/x.pgm"]))
        ] = b"x"
    return h.zip_of(members)


def fuzz_names(count: int, seeds: list[str] | None = None, start: int = 0) -> list[str]:
    seeds = seeds or sorted(SEEDS)
    return [f"fuzz:{seeds[i % len(seeds)]}:{start + i}" for i in range(count)]


_SEED_CACHE: dict[str, tuple[str, bytes]] = {}


def _fuzz(seed: str, i: int, scratch: Path) -> Callable[[], Any]:
    if seed not in _SEED_CACHE:
        _SEED_CACHE[seed] = SEEDS[seed]()
    filename, data = _SEED_CACHE[seed]
    rng = np.random.default_rng([zlib.crc32(seed.encode()), i])
    if seed in ("roszip", "npz", "ckpt") and rng.random() < 0.7:
        data = mutate_zip(data, rng)
    else:
        data = mutate(data, rng, text=seed in ("yaml", "obj"))
    if seed == "ckpt":
        return (nts if rng.random() < 0.5 else ckpt)(_write(scratch, filename, data))
    if seed == "npz":
        return saved(_write(scratch, filename, data))
    if seed == "yaml":
        return yaml_first(data)
    return upload(filename, data)


def build(name: str, scratch: Path) -> Callable[[], Any]:
    if name.startswith("fuzz:"):
        _, seed, i = name.split(":")
        return _fuzz(seed, int(i), scratch)
    return _regression()[name][1](scratch)
