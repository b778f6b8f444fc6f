"""Scene uploads: size and name checks, ROS maps in two files, and this session's imports.

A ROS map may arrive as its YAML first, then the image the YAML names; the pair becomes one
zip import. Only data is read: the YAML with the scenes package's map loader (no aliases,
bounded depth and size), a zip's directory with its archive checks, the image not at all
(the scenes importer parses both later). Nothing uploaded is unpickled or run.

Parsing happens outside the uploads lock: the lock only guards the bookkeeping (the pending
YAML, the names taken, the scenes stored), so a slow or hostile file never blocks another
browser listing scenes, starting an episode or uploading.
"""

from __future__ import annotations

import io
import posixpath
import re
import threading
import zipfile
from typing import Any

from lab.session.errors import SessionError

DEFAULT_MAX_UPLOAD_BYTES = 50 * 1024 * 1024
YAML_SUFFIXES = (".yaml", ".yml")
_SAFE_NAME = re.compile(r"[^A-Za-z0-9_.-]+")


def is_yaml(filename: str) -> bool:
    return filename.lower().endswith(YAML_SUFFIXES)


def sanitize_filename(filename: Any) -> str:
    """An uploaded file name -> a safe base name (no folders, no odd characters, <= 64 chars)."""
    if not isinstance(filename, str) or not filename.strip():
        raise SessionError("an upload needs a file name")
    base = re.split(r"[\\/]", filename.strip())[-1]
    if "." in base:
        stem, ext = base.rsplit(".", 1)
        ext = _SAFE_NAME.sub("", ext).lower()[:8]
    else:
        stem, ext = base, ""
    stem = _SAFE_NAME.sub("_", stem).strip("._-")[:56] or "upload"
    return f"{stem}.{ext}" if ext else stem


def unique_name(stem: str, taken: set[str]) -> str:
    """The scenes package's safe form of ``stem``, numbered if a scene already has that name."""
    from lab.scenes import SceneError, safe_name

    try:
        stem = safe_name(stem)
    except SceneError:
        stem = "upload"
    if stem not in taken:
        return stem
    i = 2
    while f"{stem}-{i}" in taken:
        i += 1
    return f"{stem}-{i}"


def check_upload(filename: Any, data: Any, max_bytes: int) -> tuple[str, bytes]:
    """-> (safe file name, bytes); SessionError if not bytes, empty or over ``max_bytes``."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise SessionError(f"upload data must be bytes, not {type(data).__name__}")
    data = bytes(data)
    if len(data) > max_bytes:
        raise SessionError(
            f"upload {filename!r} is {len(data) / 2**20:.1f} MB, "
            f"over the {max_bytes / 2**20:.0f} MB limit"
        )
    if len(data) == 0:
        raise SessionError(f"upload {filename!r} is empty")
    return sanitize_filename(filename), data


def ros_map_image(filename: str, data: bytes) -> str:
    """The image path a ROS map_server YAML names (relative, inside its folder).

    SessionError (one line) for a YAML the map loader refuses: unreadable, aliases,
    deep nesting, huge scalars, no 'image', or an image outside its folder.
    """
    from lab.scenes import SceneError
    from lab.scenes.rosmap import map_image_name

    try:
        return map_image_name(data, filename)
    except SceneError as e:
        raise SessionError(f"upload {filename!r} rejected: {e}") from e


def check_zip(filename: str, data: bytes) -> None:
    """Refuse a zip upload early from its directory alone (entries, names, sizes, methods)."""
    from lab.scenes import SceneError
    from lab.scenes.archive import check_zip_bytes

    try:
        check_zip_bytes(data, filename)
    except SceneError as e:
        raise SessionError(f"upload {filename!r} rejected: {e}") from e


def zip_ros_map(yaml_name: str, yaml_data: bytes, image_path: str, image_data: bytes) -> bytes:
    """A zip holding the YAML and its image where the YAML expects it."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(yaml_name, yaml_data)
        zf.writestr(image_path, image_data)
    return buf.getvalue()


class Uploads:
    """The scenes uploaded into one session (selectable by name even if not saved) and a ROS
    map YAML awaiting its image. Thread-safe; a refused upload stores nothing."""

    def __init__(self, max_bytes: int = DEFAULT_MAX_UPLOAD_BYTES):
        self.max_bytes = int(max_bytes)
        self._lock = threading.RLock()
        self._scenes: dict[str, Any] = {}
        self._pending_yaml: tuple[str, bytes, str] | None = None
        self._reserved: set[str] = set()  # names of imports in progress

    def get(self, name: str) -> Any | None:
        with self._lock:
            return self._scenes.get(name)

    def rows(self, known: set[str]) -> list[dict]:
        """Rows (name, source, explorable_m2) of the uploads whose names are not in ``known``."""
        with self._lock:
            return [
                {"name": n, "source": s.source, "explorable_m2": s.explorable_m2}
                for n, s in self._scenes.items()
                if n not in known
            ]

    def add(self, filename: Any, data: Any, taken: Any) -> dict:
        """Import one upload. ``taken()`` -> the scene names in use (asked outside the lock).

        Returns ``{"status": "imported", "name", "source", "explorable_m2"}`` or
        ``{"status": "waiting", "needs": image, "message"}`` (a ROS map YAML).
        """
        safe, data = check_upload(filename, data, self.max_bytes)
        if is_yaml(safe):
            image = ros_map_image(safe, data)
            with self._lock:
                self._pending_yaml = (safe, data, image)
            needs = posixpath.basename(image)
            return {
                "status": "waiting",
                "needs": needs,
                "message": f"ROS map {safe} received: now upload its image {needs}",
            }
        in_use = set(taken())  # may read scene files: not under the lock
        with self._lock:
            pending = self._pending_yaml
            paired = (
                pending is not None and sanitize_filename(posixpath.basename(pending[2])) == safe
            )
            import_name = pending[0].rsplit(".", 1)[0] + ".zip" if paired else safe
            stem = import_name.rsplit(".", 1)[0] if "." in import_name else import_name
            # Reserved until stored: two uploads of one name at once get two names.
            name = unique_name(stem, in_use | set(self._scenes) | self._reserved)
            self._reserved.add(name)
        try:
            scene = self._parse(safe, import_name, name, pending if paired else None, data)
        finally:
            with self._lock:
                self._reserved.discard(name)
        with self._lock:
            if paired and self._pending_yaml is pending:
                self._pending_yaml = None
            self._scenes[scene.name] = scene
        return {
            "status": "imported",
            "name": scene.name,
            "source": scene.source,
            "explorable_m2": float(scene.explorable_m2),
        }

    @staticmethod
    def _parse(safe: str, import_name: str, name: str, pending: tuple | None, data: bytes) -> Any:
        """The scene of one upload (its ROS YAML ``pending`` beside it); SessionError only."""
        from lab.scenes import SceneError, import_scene_bytes

        if pending is not None:
            yaml_name, yaml_data, image_path = pending
            data = zip_ros_map(yaml_name, yaml_data, image_path, data)
        elif import_name.lower().endswith(".zip"):
            check_zip(safe, data)
        try:
            return import_scene_bytes(import_name, data, name=name)
        except SceneError as e:
            raise SessionError(f"upload {safe!r} rejected: {e}") from e
        except Exception as e:  # a parser bug on hostile input is still a refused upload
            raise SessionError(f"upload {safe!r} rejected: {type(e).__name__}: {e}") from e
