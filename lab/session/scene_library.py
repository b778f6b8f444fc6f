"""The scenes half of `Session` (a mixin using the session's uploads and listeners): the
scenes a session can reset into (bundled, the user's library and this session's uploads),
importing an upload, and resolving a scene reference.
"""

from __future__ import annotations

from typing import Any

from lab.session.errors import SessionError
from lab.session.validators import as_scene_ref, shown


class SceneLibrary:
    """Mixed into `Session`."""

    def list_scenes(self) -> list[dict]:
        """Bundled and user scenes (and this session's uploads): name, source, explorable_m2."""
        from lab.scenes import list_scenes

        rows = [dict(r) for r in list_scenes()]
        return rows + self.uploads.rows({r["name"] for r in rows})

    def import_scene(self, filename: str, data: bytes) -> dict:
        """Import an uploaded file (floor plan, ROS map zip, mesh); it is then selectable by name.

        A ROS map may also come as two uploads: its YAML first (kept, nothing imported yet),
        then the image the YAML names. Returns ``{"status": "imported", "name", "source",
        "explorable_m2"}`` or ``{"status": "waiting", "needs": image, "message"}``.
        Refused (SessionError, nothing stored) when too large, of an unsafe or unsupported
        name, or not a valid scene. Content is only parsed as data, never executed, and
        with no lock held: other callers' reads, resets and uploads go on meanwhile.
        """
        row = self.uploads.add(filename, data, lambda: {r["name"] for r in self.list_scenes()})
        if row["status"] == "imported":
            self._notify("scenes")
        return row

    def _resolve_scene(self, ref: Any):
        from lab.scenes import Scene, SceneError, load_scene

        if isinstance(ref, Scene):
            return ref
        ref = as_scene_ref(ref)
        uploaded = self.uploads.get(ref) if isinstance(ref, str) else None
        if uploaded is not None:
            return uploaded
        try:
            return load_scene(ref)
        except SceneError as e:
            raise SessionError(f"unknown scene {shown(str(ref))}: {e}") from e
        except FileNotFoundError as e:
            raise SessionError(f"unknown scene {shown(str(ref))}: {e}") from e
