"""Replaying a recording inside a session: which recording, which frame, and its scene."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lab.session.agents import canonical_name
from lab.session.errors import SessionError
from lab.session.recording import Recording
from lab.session.validators import as_int


class Replay:
    """An open `Recording` and the frame shown; `view()` is that frame's episode view."""

    def __init__(self, path: str | Path, resolve_scene: Any):
        """``resolve_scene(name) -> Scene`` (SessionError if unknown). Raises SessionError
        before anything is kept if the file is bad or its scene is not available here."""
        self.recording = Recording(path)
        name = self.recording.meta["scene"]
        try:
            self.scene = resolve_scene(name)
        except SessionError as e:
            raise SessionError(
                f"cannot replay {Path(path).name!r}: its scene {name!r} is not available ({e})"
            ) from None
        self.frame = self.recording.frames - 1
        self._view: dict | None = None

    @property
    def decision(self) -> int:
        return int(self.recording.data["decisions"][self.frame])

    def seek(self, decision: Any) -> None:
        """Show the frame right after decision ``decision`` (0: the reset)."""
        self.seek_frame(self.recording.frame_of_decision(as_int(decision, "decision")))

    def seek_frame(self, frame: Any) -> None:
        frame = as_int(frame, "frame")
        if not 0 <= frame < self.recording.frames:
            raise SessionError(
                f"frame {frame} is outside the recording (0..{self.recording.frames - 1})"
            )
        if frame != self.frame:
            self.frame, self._view = frame, None

    def view(self) -> dict:
        if self._view is None:
            self._view = self.recording.view(self.frame)
        return _copy(self._view)

    def status(self) -> dict:
        """Plain dict for views: path, frame, frames, decision, decisions, agent."""
        rec = self.recording
        return {
            "path": str(rec.path),
            "name": rec.path.name,
            "frame": self.frame,
            "frames": rec.frames,
            "decision": self.decision,
            "decisions": rec.decisions,
            "agent": canonical_name(rec.meta["agent"]),  # recordings of any age
        }


def _copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return value.copy() if hasattr(value, "copy") else value
