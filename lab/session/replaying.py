"""The recording and replay half of `Session` (a mixin: it uses the session's lock, episode,
agent name and listeners). Recording writes each finished episode to LAB_HOME/recordings;
replay shows any frame of a recording in place of the live episode.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from lab.session.errors import SessionError
from lab.session.recording import Recorder
from lab.session.replay import Replay
from lab.session.views import episode_view

log = logging.getLogger(__name__)


class RecordAndReplay:
    """Mixed into `Session`; see there for the lock and listener rules."""

    @property
    def recording(self) -> bool:
        """Whether episodes are recorded (from the next reset; the current one if turned on
        before its first decision)."""
        return self._record

    def set_recording(self, on: bool) -> None:
        with self._lock:
            self._record = bool(on)
            ep = self._episode
            if not on:
                self._recorder = None
            elif self._recorder is None and ep is not None and ep.decisions == 0 and ep.steps == 0:
                self._recorder = Recorder(episode_view(ep, self.goals), self.agent_name)

    def save_recording(self, path: str | Path | None = None) -> Path:
        """Write the episode recorded so far (default: under LAB_HOME/recordings)."""
        with self._lock:
            if self._recorder is None:
                raise SessionError(
                    "this episode is not being recorded: turn recording on and reset"
                )
            written = self._recorder.save(path)
            self.last_recording = written
        self._notify("recording")
        return written

    def _record_frame(self, kind: str) -> Recorder | None:
        # Under the lock. -> the recorder to write once the lock is released (episode over).
        rec = self._recorder
        if rec is None:
            return None
        rec.add(episode_view(self._episode, self.goals), kind)
        return rec if self._episode.done else None

    def _write_recording(self, rec: Recorder | None) -> None:
        if rec is None or len(rec.frames) < 2 or rec.saved_frames == len(rec.frames):
            return  # nothing recorded, or all of it written already
        try:
            path = rec.save()
        except Exception:  # a full disk must not stop the episode
            log.exception("cannot write the recording")
            return
        with self._lock:
            self.last_recording = path
        self._notify("recording")

    @property
    def replaying(self) -> bool:
        return self._replay is not None

    def open_recording(self, path: str | Path) -> dict:
        """Replay ``path``: live stepping pauses and `snapshot()` shows the recording, at its
        last frame. SessionError (nothing changed) for a corrupt or foreign file."""
        replay = Replay(path, self._resolve_scene)  # reads and checks everything first
        self.pause()
        with self._lock:
            self._check_open()
            self._replay = replay
            self._version += 1
            out = replay.recording.summary()
        self._notify("replay")
        return out

    def seek(self, decision: int) -> dict:
        """Show the recorded state right after ``decision`` (0: the reset); -> `snapshot()`."""
        with self._lock:
            if self._replay is None:
                raise SessionError("no recording is open: open_recording(path) first")
            self._replay.seek(decision)
            self._version += 1
        self._notify("replay")
        return self.snapshot()

    def seek_frame(self, frame: int) -> dict:
        """Like `seek`, by frame (every reset, decision and teleop motion is a frame)."""
        with self._lock:
            if self._replay is None:
                raise SessionError("no recording is open: open_recording(path) first")
            self._replay.seek_frame(frame)
            self._version += 1
        self._notify("replay")
        return self.snapshot()

    def live(self) -> None:
        """Close the replay; the live episode is shown again. No-op when not replaying."""
        with self._lock:
            if self._replay is None:
                return
            self._replay = None
            self._version += 1
        self._notify("replay")

    @property
    def shown_scene(self) -> Any:
        """The `Scene` that `snapshot()` shows: the replayed one while replaying."""
        with self._lock:
            return self._episode.scene if self._replay is None else self._replay.scene
