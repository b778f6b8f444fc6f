"""Scene archives: the zip of an upload and the ``.npz`` of a saved scene, read within limits.

`unpack_zip` validates a whole upload zip from its central directory (entry count, names,
symlinks, encryption, methods, declared sizes) and streams each entry with a cap before
anything is imported; `read_scene_arrays` sizes every array of a saved scene from its header
before loading it. Both raise SceneError only. The session's upload path calls these; the
zip format itself is handled by `lab.safezip`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lab import limits, safezip
from lab.scenes.scene import SceneError

SCENE_KEYS = ("grid", "heights", "colors", "origin", "resolution", "start_poses", "wall_height",
              "meta", "mesh_glb")
_GRID_KEYS = ("grid", "heights", "colors")


def unpack_zip(path: Path, dest: Path) -> list[Path]:
    """Check and extract the zip at `path` into the empty folder `dest`; returns the files."""
    try:
        fp = open(path, "rb")
    except OSError as e:
        raise SceneError(f"cannot read {path.name}: {e.strerror or type(e).__name__}") from None
    with fp:
        zf = safezip.open_zip(fp, path.name, SceneError, limits.MAX_ZIP_ENTRIES)
        with zf:
            files = safezip.check_entries(zf, path.name, SceneError)
            return safezip.extract(zf, files, dest, path.name, SceneError)


def check_zip_bytes(data: bytes, name: str) -> list[str]:
    """The file names inside upload bytes `data`, after the same checks as `unpack_zip`
    (nothing is decompressed). For callers that want to refuse a zip early."""
    import io

    zf = safezip.open_zip(io.BytesIO(data), name, SceneError, limits.MAX_ZIP_ENTRIES)
    with zf:
        return [info.filename for info in safezip.check_entries(zf, name, SceneError)]


def parse_meta(raw: Any, name: str) -> dict:
    """A saved scene's JSON metadata (a 0-d unicode array), bounded in size and depth."""
    text = (str(raw) if isinstance(raw, np.ndarray) and raw.ndim == 0 and raw.dtype.kind == "U"
            else None)
    if text is None:
        raise SceneError(f"scene file {name} has malformed metadata")
    if len(text) > limits.MAX_META_BYTES:
        raise SceneError(f"scene file {name} has {len(text):,} characters of metadata")
    depth = max_json_depth(text)
    if depth > limits.MAX_JSON_DEPTH:
        raise SceneError(f"scene file {name} has metadata nested {depth} deep")
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError):
        raise SceneError(f"scene file {name} has unreadable metadata") from None
    if not isinstance(meta, dict):
        raise SceneError(f"scene file {name} has metadata that is not an object")
    return meta


def max_json_depth(text: str) -> int:
    """Bracket nesting of a JSON text (an upper bound: brackets inside strings count too)."""
    opens = np.frombuffer(text.encode("utf-8", "surrogatepass"), np.uint8)
    step = (np.isin(opens, (91, 123)).astype(np.int32) - np.isin(opens, (93, 125)).astype(np.int32))
    return int(np.cumsum(step).max(initial=0))


def _check_shapes(headers: dict[str, tuple], name: str) -> None:
    """Grid-shaped arrays within MAX_GRID_CELLS and agreeing; small arrays small."""
    want_ndim = {"grid": 2, "heights": 2, "colors": 3, "origin": 1, "resolution": 0,
                 "start_poses": 2, "wall_height": 0, "meta": 0, "mesh_glb": 1}
    for key in ("grid", "heights", "colors", "origin", "resolution", "start_poses", "wall_height",
                "meta"):
        if key not in headers:
            raise SceneError(f"scene file {name} is unreadable or corrupt (no {key!r})")
    for key, (shape, dtype) in headers.items():
        if len(shape) != want_ndim[key]:
            raise SceneError(f"scene file {name}: {key!r} has shape {shape}")
        if (key == "meta") != (dtype.kind == "U"):
            raise SceneError(f"scene file {name}: {key!r} has dtype {dtype}")
    shape = headers["grid"][0]
    if shape[0] * shape[1] > limits.MAX_GRID_CELLS:
        raise SceneError(f"scene file {name} has a {shape[1]}x{shape[0]} grid, more than "
                         f"{limits.MAX_GRID_CELLS:,} cells")
    if headers["heights"][0] != shape or headers["colors"][0] != shape + (3,):
        raise SceneError(f"scene file {name}: grid, heights and colors disagree in shape")
    if headers["origin"][0] != (2,):
        raise SceneError(f"scene file {name}: 'origin' has shape {headers['origin'][0]}")
    n, k = headers["start_poses"][0]
    if k != 3 or not 1 <= n <= limits.MAX_START_POSES:
        raise SceneError(f"scene file {name}: 'start_poses' has shape {(n, k)}")
    if "mesh_glb" in headers and headers["mesh_glb"][1] != np.uint8:
        raise SceneError(f"scene file {name}: 'mesh_glb' is not bytes")


def read_scene_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a saved scene, every header checked before any array is loaded."""
    name = path.name
    try:
        fp = open(path, "rb")
    except OSError as e:
        raise SceneError(
            f"cannot read scene file {name}: {e.strerror or type(e).__name__}"
        ) from None
    with fp:
        zf = safezip.open_zip(fp, name, SceneError, len(SCENE_KEYS))
        with zf:
            infos = safezip.check_entries(zf, name, SceneError, max_total=limits.MAX_FILE_BYTES * 2,
                                          max_entry=limits.MAX_FILE_BYTES)
            headers, by_key = {}, {}
            for info in infos:
                key = info.filename[:-4] if info.filename.endswith(".npy") else None
                if key not in SCENE_KEYS:
                    raise SceneError(
                        f"scene file {name} holds an unexpected entry {info.filename[:80]!r}"
                    )
                shape, dtype, nbytes = safezip.npy_header(zf, info, name, SceneError)
                if key == "meta" and nbytes > 4 * limits.MAX_META_BYTES:
                    raise SceneError(f"scene file {name} has {nbytes:,} bytes of metadata")
                if key == "mesh_glb" and nbytes > limits.MAX_FILE_BYTES:
                    raise SceneError(
                        f"scene file {name} holds a mesh over "
                        f"{limits.MAX_FILE_BYTES // limits.MIB} MiB"
                    )
                headers[key], by_key[key] = (shape, dtype), info
            _check_shapes(headers, name)
            return {
                key: safezip.read_npy(zf, info, name, SceneError) for key, info in by_key.items()
            }


def read_scene_meta(path: Path) -> dict:
    """Only the metadata of a saved scene (the layers are not read)."""
    name = path.name
    try:
        fp = open(path, "rb")
    except OSError as e:
        raise SceneError(
            f"cannot read scene file {name}: {e.strerror or type(e).__name__}"
        ) from None
    with fp:
        zf = safezip.open_zip(fp, name, SceneError, len(SCENE_KEYS))
        with zf:
            try:
                info = zf.getinfo("meta.npy")
            except KeyError:
                raise SceneError(
                    f"scene file {name} is unreadable or corrupt (no metadata)"
                ) from None
            safezip.check_entries(zf, name, SceneError, max_total=limits.MAX_FILE_BYTES * 2,
                                  max_entry=limits.MAX_FILE_BYTES)
            _, dtype, nbytes = safezip.npy_header(zf, info, name, SceneError)
            if dtype.kind != "U" or nbytes > 4 * limits.MAX_META_BYTES:
                raise SceneError(f"scene file {name} has malformed metadata")
            return parse_meta(safezip.read_npy(zf, info, name, SceneError), name)

