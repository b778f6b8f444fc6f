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

from lab.scenes.build import finalize_scene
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
    try:
        with np.load(path, allow_pickle=False) as z:
            return json.loads(str(z["meta"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as e:
        raise SceneError(f"scene file {Path(path).name} is unreadable or corrupt ({type(e).__name__})") from None


def read_scene(path: str | Path) -> Scene:
    """Load a saved scene (re-validated; the explorable area is recomputed)."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"scene file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data["meta"]))
        grid, heights, colors = data["grid"], data["heights"].astype(np.float32), data["colors"]
        origin = tuple(float(v) for v in data["origin"])
        resolution = float(data["resolution"])
        start_poses, wall_height = data["start_poses"], float(data["wall_height"])
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as e:
        raise SceneError(f"scene file {path.name} is unreadable or corrupt ({type(e).__name__})") from None
    if int(meta.get("format", 0)) > FORMAT_VERSION:
        raise SceneError(f"scene file {path.name} has format {meta.get('format')}, newer than "
                         f"this lab reads ({FORMAT_VERSION})")
    mesh = None
    if "mesh_glb" in data:
        import trimesh

        try:
            loaded = trimesh.load(io.BytesIO(data["mesh_glb"].tobytes()), file_type="glb", force="scene")
            mesh = loaded.to_geometry() if hasattr(loaded, "to_geometry") else loaded.dump(concatenate=True)
        except Exception as e:  # trimesh raises many types on bad bytes
            raise SceneError(f"scene file {path.name} holds a corrupt mesh ({type(e).__name__})") from None
    return finalize_scene(
        meta.get("name", path.stem), meta.get("source", f"file:{path.name}"), grid,
        heights=heights, colors=colors, origin=origin, start_poses=start_poses,
        wall_height=wall_height, mesh=mesh, resolution=resolution,
    )
