"""Finding, listing, loading and importing scenes: bundled, user (LAB_HOME), generated, files.

Lookup order of `load_scene(ref)`: a bundled name, a user scene name, a generated name
(``train-17``, ``val-3``, ``test-0``, ``apartment-42``, ``office-7``), then a file path (a saved
``.npz`` or anything importable).
"""

from __future__ import annotations

import dataclasses
import functools
import re
import tempfile
from pathlib import Path, PurePosixPath
from typing import Any

from lab import limits, paths
from lab.scenes.archive import unpack_zip
from lab.scenes.build import MAX_EXTENT_M, check_resolution, safe_name
from lab.scenes.floorplan import import_floorplan
from lab.scenes.generator import KINDS, SPLITS, generate, split_scene
from lab.scenes.mesh_import import MESH_SUFFIXES, import_mesh
from lab.scenes.rosmap import import_rosmap
from lab.scenes.scene import Scene, SceneError
from lab.scenes.storage import read_meta, read_scene, save_scene, scene_meta

BUNDLED: list[str] = [
    "cosy-flat", "studio", "l-flat", "long-office", "open-plan", "family-house", "lse-arena",
    "mesh-loft", "rambling-house",
]
DEFAULT_SCENE: str = "cosy-flat"
SMALL_SCENE: str = "studio"  # ~30 m^2: a frontier agent covers it in 1000 steps

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm")
YAML_SUFFIXES = (".yaml", ".yml")
SUPPORTED_SUFFIXES = IMAGE_SUFFIXES + YAML_SUFFIXES + MESH_SUFFIXES + (".zip", ".npz")
MAX_UPLOAD_BYTES = limits.MAX_FILE_BYTES
_GENERATED = re.compile(rf"^({'|'.join(list(SPLITS) + list(KINDS))})-(\d{{1,18}})$")


def bundled_path(name: str) -> Path:
    return paths.BUNDLED_SCENES_DIR / f"{name}.npz"


def user_scene_path(name: str) -> Path:
    return paths.user_scenes_dir() / f"{safe_name(name)}.npz"


@functools.lru_cache(maxsize=32)
def _read_cached(path: str, mtime_ns: int, size: int) -> Scene:
    return read_scene(path)


def _read(path: Path) -> Scene:
    st = path.stat()
    return _read_cached(str(path.resolve()), st.st_mtime_ns, st.st_size)


def _generated(ref: str) -> Scene | None:
    m = _GENERATED.match(ref)
    if m is None:
        return None
    what, number = m.group(1), int(m.group(2))
    if what in SPLITS:
        return split_scene(what, number)
    return generate(number, what)


def _is_file(path: Path) -> bool:
    """`path.is_file()` that is False for names the OS refuses (too long, NUL bytes)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def load_scene(ref: "str | Path | Scene") -> Scene:
    """A scene by bundled name, user name, generated name, saved file or importable file."""
    if isinstance(ref, Scene):
        return ref
    if not isinstance(ref, (str, Path)):
        raise SceneError(f"a scene is a name or a path, not {type(ref).__name__}")
    text = str(ref)
    if len(text) > 4096 or "\x00" in text:
        raise SceneError(f"no scene or file {text[:60]!r}... (the name is not a usable path)")
    if isinstance(ref, str) and re.fullmatch(r"[A-Za-z0-9_-]+", ref):
        if ref in BUNDLED and bundled_path(ref).is_file():
            return _read(bundled_path(ref))
        user = paths.user_scenes_dir() / f"{ref}.npz"
        if _is_file(user):
            return _read(user)
        scene = _generated(ref)
        if scene is not None:
            return scene
    path = Path(text).expanduser()
    if _is_file(path):
        if path.suffix.lower() == ".npz":
            return _read(path)
        return import_scene(path, save=False)
    users = (sorted(p.stem for p in paths.user_scenes_dir().glob("*.npz"))
             if paths.user_scenes_dir().is_dir() else [])
    raise SceneError(f"no scene or file {text!r} (bundled: {', '.join(BUNDLED)}"
                     f"{'; user: ' + ', '.join(users) if users else ''}; or e.g. train-0, val-3)")


def _entry(path: Path, origin: str) -> dict[str, Any]:
    try:
        meta = read_meta(path)
    except SceneError as e:
        return {"name": path.stem, "source": origin, "explorable_m2": None, "origin": origin,
                "path": str(path), "error": str(e)}
    return {
        "name": path.stem,
        "source": meta.get("source", origin),
        "explorable_m2": meta.get("explorable_m2"),
        "extent_m": meta.get("extent_m"),
        "start_poses": meta.get("start_poses"),
        "has_mesh": bool(meta.get("has_mesh", False)),
        "origin": origin,
        "path": str(path),
        "default": origin == "bundled" and path.stem == DEFAULT_SCENE,
    }


def list_scenes() -> list[dict[str, Any]]:
    """Bundled then user scenes: dicts with name, source, explorable_m2, extent_m, origin
    ("bundled" or "user"), path, has_mesh, default (and error for an unreadable user file)."""
    out = [_entry(bundled_path(n), "bundled") for n in BUNDLED if bundled_path(n).is_file()]
    udir = paths.user_scenes_dir()
    if udir.is_dir():
        out += [_entry(p, "user") for p in sorted(udir.glob("*.npz")) if not p.name.startswith(".")]
    return out


def scene_summary(scene: Scene) -> dict[str, Any]:
    """The JSON object the CLI prints for a scene."""
    meta = scene_meta(scene)
    meta.pop("format")
    meta["origin_xy"] = [round(v, 4) for v in scene.origin]
    meta["shape"] = list(scene.shape)
    return meta


def _import_zip(path: Path, name: str | None, source_name: str | None = None, **kw: Any) -> Scene:
    """A zip holding a ROS yaml + image, or a single importable file (e.g. an OBJ + MTL).

    The whole archive is checked before anything is unpacked (`archive.unpack_zip`), and
    what it holds may reference only its own entries (a yaml's image, a mesh's materials).
    """
    with tempfile.TemporaryDirectory(prefix="lab-zip-") as tmp:
        root = Path(tmp)
        files = [p for p in unpack_zip(path, root) if not p.name.startswith(".")]
        for group in (YAML_SUFFIXES, MESH_SUFFIXES, IMAGE_SUFFIXES):
            hits = sorted(p for p in files if p.suffix.lower() in group)
            if hits:
                if len(hits) > 1 and group is not IMAGE_SUFFIXES:
                    raise SceneError(
                        f"{path.name} holds several {hits[0].suffix} files; put one scene per zip"
                    )
                return _import_file(hits[0], name or path.stem,
                                    source_name=source_name or path.name, root=root, **kw)
        raise SceneError(f"{path.name} holds no ROS map yaml, mesh or floor-plan image")


def _import_file(path: Path, name: str, resolution: float | None = None, y_up: bool = False,
                 max_extent_m: float = MAX_EXTENT_M, source_name: str | None = None,
                 root: Path | None = None) -> Scene:
    """`root`: the unpacked upload the file came from; it may reference nothing outside."""
    suffix = path.suffix.lower()
    if suffix in IMAGE_SUFFIXES:
        scene = import_floorplan(path, name, resolution, max_extent_m)
    elif suffix in YAML_SUFFIXES:
        scene = import_rosmap(path, name, resolution, max_extent_m, confine=root is not None)
    elif suffix in MESH_SUFFIXES:
        scene = import_mesh(path, name, y_up, max_extent_m, root=root)
    elif suffix == ".zip":
        if root is not None:
            raise SceneError(f"{path.name} is a zip inside a zip; upload the inner zip itself")
        return _import_zip(path, name, resolution=resolution, y_up=y_up, max_extent_m=max_extent_m,
                           source_name=source_name)
    elif suffix == ".npz":
        scene = dataclasses.replace(read_scene(path), name=name)
    else:
        raise SceneError(f"unsupported scene file type {suffix or '(none)'!r} for {path.name} "
                         f"(supported: {', '.join(SUPPORTED_SUFFIXES)})")
    if source_name is not None:
        kind = scene.source.split(":", 1)[0]
        scene = dataclasses.replace(scene, source=f"{kind}:{source_name}")
    return scene


def import_scene(path: "str | Path", name: str | None = None, resolution: float | None = None,
                 y_up: bool = False, save: bool = True, force: bool = False,
                 max_extent_m: float = MAX_EXTENT_M) -> Scene:
    """Import a floor plan, ROS map (yaml, or zip of yaml + image), mesh or saved scene.

    Args:
      path: the file.
      name: the scene's name (sanitised); default the file's stem.
      resolution: metres per pixel of a floor plan (default 0.05) or ROS map (default: the
        yaml's); not used by meshes, whose grid is always 5 cm.
      y_up: the mesh's up axis is +y (default +z).
      save: write it to the user scenes folder (LAB_HOME/scenes/<name>.npz).
      force: overwrite an existing user scene of that name.
      max_extent_m: the largest allowed side in metres.
    Raises:
      SceneError naming the problem; nothing is written then.
    """
    return _import_and_save(
        Path(path).expanduser(), name, resolution, y_up, save, force, max_extent_m
    )


def _import_and_save(path: Path, name: str | None, resolution: float | None, y_up: bool, save: bool,
                     force: bool, max_extent_m: float, source_name: str | None = None) -> Scene:
    if resolution is not None:
        check_resolution(resolution)
    if not _is_file(path):
        try:
            exists = path.exists()
        except (OSError, ValueError):
            exists = False
        raise SceneError(f"{path} is not a file" if exists else f"no such file: {str(path)[:200]}")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise SceneError(f"unsupported scene file type {path.suffix.lower() or '(none)'!r} for "
                         f"{path.name} (supported: {', '.join(SUPPORTED_SUFFIXES)})")
    final_name = safe_name(name if name is not None else path.stem)
    if save:
        _check_target(final_name, force)
    scene = _import_file(path, final_name, resolution=resolution, y_up=y_up,
                         max_extent_m=max_extent_m, source_name=source_name)
    if save:
        _check_target(final_name, force)
        save_scene(scene, user_scene_path(final_name))
        _read_cached.cache_clear()
    return scene


def _check_target(name: str, force: bool) -> None:
    if name in BUNDLED:
        raise SceneError(f"scene name {name!r} is taken by a bundled scene; choose another --name")
    if _GENERATED.match(name):
        raise SceneError(f"scene name {name!r} looks like a generated scene; choose another --name")
    if user_scene_path(name).exists() and not force:
        raise SceneError(f"a user scene named {name!r} already exists (use --force to overwrite)")


def import_scene_bytes(filename: str, data: bytes, **kw: Any) -> Scene:
    """`import_scene` for an upload: `filename` only chooses the type and default name."""
    base = PurePosixPath(str(filename).replace("\\", "/")).name
    suffix = PurePosixPath(base).suffix.lower()
    if not base or suffix not in SUPPORTED_SUFFIXES:
        raise SceneError(f"unsupported scene file type {suffix or '(none)'!r} for {filename!r} "
                         f"(supported: {', '.join(SUPPORTED_SUFFIXES)})")
    if suffix in YAML_SUFFIXES:
        raise SceneError(
            "a ROS map yaml needs its image: upload a .zip holding the yaml and the image"
        )
    if not isinstance(data, (bytes, bytearray, memoryview)) or len(data) == 0:
        raise SceneError(f"upload {base!r} is empty")
    if len(data) > MAX_UPLOAD_BYTES:
        raise SceneError(f"upload {base!r} is larger than {MAX_UPLOAD_BYTES >> 20} MiB")
    stem = PurePosixPath(base).stem
    kw.setdefault("name", stem)
    with tempfile.TemporaryDirectory(prefix="lab-upload-") as tmp:
        path = Path(tmp) / f"{safe_name(stem)}{suffix}"
        path.write_bytes(bytes(data))
        return _import_and_save(path, kw.pop("name"), kw.pop("resolution", None),
                                kw.pop("y_up", False), kw.pop("save", True), kw.pop("force", False),
                                kw.pop("max_extent_m", MAX_EXTENT_M), source_name=base, **kw)
