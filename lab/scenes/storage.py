"""The saved-scene file: one ``.npz`` (no pickle) holding the layers, metadata and mesh.

Keys: ``grid [H, W] uint8``, ``heights [H, W] float16`` (centimetre precision is plenty),
``colors [H, W, 3] uint8``, ``origin [2]``, ``resolution []``, ``start_poses [N, 3]``,
``wall_height []``, ``meta`` (a JSON string: format version, name, source, explorable_m2,
extent_m) and, for imported meshes, ``mesh_glb`` (the kept render mesh as GLB bytes).

Writes are atomic (temporary file in the same folder, then rename) and byte-reproducible
(fixed zip timestamps), so that regenerating the bundled scenes gives identical files.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from lab.scenes.archive import parse_meta, read_scene_arrays, read_scene_meta
from lab.scenes.build import finalize_scene
from lab.scenes.meshcheck import SafeResolver, check_mesh_bytes
from lab.scenes.scene import Scene, SceneError

FORMAT_VERSION = 1


def scene_meta(scene: Scene) -> dict[str, Any]:
    w, h = scene.extent_m
    return {
        "format": FORMAT_VERSION,
        "name": scene.name,
        "source": scene.source,
        "explorable_m2": round(scene.explorable_m2, 3),
        "extent_m": [round(w, 3), round(h, 3)],
        "start_poses": int(len(scene.start_poses)),
        "has_mesh": scene.mesh is not None,
    }


def _mesh_bytes(scene: Scene) -> bytes | None:
    if scene.mesh is None:
        return None
    import trimesh

    mesh = scene.mesh
    geom = mesh if isinstance(mesh, trimesh.Scene) else trimesh.Scene(mesh)
    return geom.export(file_type="glb")


def scene_to_bytes(scene: Scene) -> bytes:
    """The `.npz` bytes of `scene` (deterministic for equal scenes)."""
    arrays: dict[str, np.ndarray] = {
        "grid": np.ascontiguousarray(scene.grid, np.uint8),
        "heights": np.ascontiguousarray(scene.heights, np.float16),
        "colors": np.ascontiguousarray(scene.colors, np.uint8),
        "origin": np.asarray(scene.origin, np.float64),
        "resolution": np.asarray(scene.resolution, np.float64),
        "start_poses": np.ascontiguousarray(scene.start_poses, np.float32),
        "wall_height": np.asarray(scene.wall_height, np.float64),
        "meta": np.asarray(json.dumps(scene_meta(scene), sort_keys=True)),
    }
    glb = _mesh_bytes(scene)
    if glb is not None:
        arrays["mesh_glb"] = np.frombuffer(glb, np.uint8)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, arr in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            member = io.BytesIO()
            np.lib.format.write_array(member, arr, allow_pickle=False)
            zf.writestr(info, member.getvalue(), compresslevel=9)
    return buf.getvalue()


def write_atomic(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file and a rename: never a partial file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; scenes are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Save `scene` to `path` (an ``.npz``), atomically."""
    path = Path(path)
    write_atomic(path, scene_to_bytes(scene))
    return path


def read_meta(path: str | Path) -> dict[str, Any]:
    """The metadata of a saved scene without loading its layers."""
    return read_scene_meta(Path(path))


def _load_glb(data: bytes, name: str):
    """The kept render mesh of a saved scene: counted before trimesh reads it, and allowed to
    reference nothing outside its own bytes."""
    import trimesh

    check_mesh_bytes(data, ".glb", f"in {name}")
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type="glb", force="scene",
                              resolver=SafeResolver(None))
        return (loaded.to_geometry() if hasattr(loaded, "to_geometry")
                else loaded.dump(concatenate=True))
    except Exception as e:  # trimesh raises many types on bad bytes
        raise SceneError(f"scene file {name} holds a corrupt mesh ({type(e).__name__})") from None


def read_scene(path: str | Path) -> Scene:
    """Load a saved scene (re-validated; the explorable area is recomputed).

    Every array is sized from its header (grid cells, start poses, mesh bytes) before any
    is loaded; the mesh's triangles are counted before it is parsed.
    """
    path = Path(path)
    try:
        found = path.is_file()
    except (OSError, ValueError):
        found = False
    if not found:
        raise SceneError(f"scene file {str(path)[:200]} does not exist")
    data = read_scene_arrays(path)
    meta = parse_meta(data["meta"], path.name)
    try:
        grid, heights, colors = data["grid"], data["heights"].astype(np.float32), data["colors"]
        origin = tuple(float(v) for v in data["origin"])
        resolution = float(data["resolution"])
        start_poses, wall_height = data["start_poses"], float(data["wall_height"])
        version = int(meta.get("format", 0))
    except (ValueError, TypeError, OverflowError) as e:
        raise SceneError(
            f"scene file {path.name} is unreadable or corrupt ({type(e).__name__})"
        ) from None
    if version > FORMAT_VERSION:
        raise SceneError(f"scene file {path.name} has format {version}, newer than "
                         f"this lab reads ({FORMAT_VERSION})")
    mesh = _load_glb(data["mesh_glb"].tobytes(), path.name) if "mesh_glb" in data else None
    name, source = meta.get("name", path.stem), meta.get("source", f"file:{path.name}")
    if not isinstance(name, str) or not isinstance(source, str) or len(source) > 4096:
        raise SceneError(f"scene file {path.name} has a malformed name or source")
    return finalize_scene(
        name, source, grid,
        heights=heights, colors=colors, origin=origin, start_poses=start_poses,
        wall_height=wall_height, mesh=mesh, resolution=resolution,
    )
