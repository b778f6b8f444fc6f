"""The Replay tab: open a recording, scrub its timeline, play it, export it, back to live.

While replaying, the session's snapshot is the recorded decision, so the 3D view, the maps,
the curve and the Tree tab all show that decision; live stepping is refused until "Back to
live". Recording of new episodes (on by default in the page) is switched here too.
"""

from __future__ import annotations

import re
import threading
from pathlib import Path
from typing import Any

from lab.server.markup import text
from lab.session import Session, SessionError
from lab.session.recording import list_recordings

NONE = "(no recordings yet)"
_STAMPED = re.compile(r"(?P<what>.+)-(?P<d>\d{8})-(?P<t>\d{6})\.npz")


def recording_label(name: str) -> str:
    """A recording's dropdown line, the part that tells recordings apart first:
    ``cosy-flat-2-frontier-20261224-134501.npz`` -> ``2026-12-24 13:45:01 · cosy-flat-2-frontier``
    (a name of another pattern is shown as it is)."""
    m = _STAMPED.fullmatch(name)
    if m is None:
        return name
    d, t = m["d"], m["t"]
    return f"{d[:4]}-{d[4:6]}-{d[6:]} {t[:2]}:{t[2:4]}:{t[4:]} · {m['what']}"


def recording_labels(paths: list[str]) -> dict[str, str]:
    """``{label: path}`` in the order of ``paths``, each label unique (a repeat gets " (2)")."""
    out: dict[str, str] = {}
    for path in paths:
        label = base = recording_label(Path(path).name)
        n = 2
        while label in out:
            label, n = f"{base} ({n})", n + 1
        out[label] = path
    return out


class ReplayPanel:
    """The Replay tab's widgets and callbacks."""

    def __init__(self, server: Any, session: Session, guard: Any, push_lock: Any):
        gui = server.gui
        self.server, self.session, self._lock = server, session, push_lock
        self._syncing = False
        self._paths: dict[str, str] = {}  # dropdown label -> recording path
        self._player: threading.Thread | None = None
        self._play_stop = threading.Event()
        self.record_cb = gui.add_checkbox(
            "Record episodes", initial_value=session.recording,
            hint="each episode goes to LAB_HOME/recordings")  # fmt: skip
        self.files_dd = gui.add_dropdown("Recording", [NONE],
                                         hint="by the time it was recorded, newest first")
        self.rescan_btn = gui.add_button("Refresh list")
        self.open_btn = gui.add_button("Open recording")
        self.slider = gui.add_slider("Decision", min=0, max=1, step=1, initial_value=0,
                                     disabled=True)  # fmt: skip
        self.play_btn = gui.add_button("Play", disabled=True)
        self.pause_btn = gui.add_button("Pause replay", disabled=True)
        self.speed = gui.add_slider("Replay speed (decisions/s)", min=0.5, max=10.0, step=0.5,
                                    initial_value=2.0)  # fmt: skip
        self.live_btn = gui.add_button("Back to live", disabled=True, color="green")
        self.export_btn = gui.add_button(
            "Download as HTML", disabled=True,
            hint="one file that plays offline in any browser")  # fmt: skip
        self.status_md = gui.add_markdown("Live: the current episode is shown.")
        g = guard
        self.record_cb.on_update(
            g("Recording", lambda e: session.set_recording(self.record_cb.value))
        )
        self.rescan_btn.on_click(g("Replay", lambda e: self.rescan()))
        self.open_btn.on_click(g("Replay", lambda e: self.open(self.files_dd.value)))
        self.slider.on_update(g("Replay", self._on_slider))
        self.play_btn.on_click(g("Replay", lambda e: self.play()))
        self.pause_btn.on_click(g("Replay", lambda e: self.stop_playing()))
        self.live_btn.on_click(g("Replay", lambda e: self.back_to_live()))
        self.export_btn.on_click(g("Export", self._on_export))
        self.rescan()

    # -- actions -------------------------------------------------------------------------------
    def rescan(self) -> list[str]:
        """Refresh the list (the episode just finished first); -> the paths offered, in the
        dropdown's order (its lines are `recording_label`s)."""
        paths = [r["path"] for r in list_recordings()]
        last = self.session.last_recording
        if last is not None and str(last) in paths:
            paths.remove(str(last))
            paths.insert(0, str(last))
        labels = recording_labels(paths)
        with self._lock:
            self._paths = labels
            self._syncing = True
            try:
                self.files_dd.options = list(labels) or [NONE]
                if self.files_dd.value not in labels:
                    self.files_dd.value = next(iter(labels)) if labels else NONE
            finally:
                self._syncing = False
        return paths

    def open(self, path: str) -> dict:
        """Replay a recording given by its path or by its line in the dropdown."""
        if path == NONE:
            raise SessionError("no recording to open: record an episode first")
        path = self._paths.get(path, path)
        self.stop_playing()
        info = self.session.open_recording(path)
        with self._lock:
            self._syncing = True
            try:
                self.slider.max = max(1, info["decisions"])
                self.slider.value = info["decisions"]
            finally:
                self._syncing = False
        self.sync()
        return info

    def seek(self, decision: int) -> None:
        self.session.seek(int(decision))

    def _on_slider(self, event: Any) -> None:
        if self._syncing or not self.session.replaying:
            return
        self.seek(int(self.slider.value))

    def play(self) -> None:
        if not self.session.replaying:
            raise SessionError("open a recording first")
        if self._player is not None and self._player.is_alive():
            return
        self._play_stop.clear()
        self._player = threading.Thread(target=self._play_loop, name="lab-replay", daemon=True)
        self._player.start()
        self.sync()

    def _play_loop(self) -> None:
        while not self._play_stop.wait(1.0 / float(self.speed.value)):
            st = self.session.snapshot()["replay"]
            if st is None or st["decision"] >= st["decisions"]:
                break
            try:
                self.session.seek(st["decision"] + 1)
            except SessionError:
                break
            with self._lock:
                self._syncing = True
                try:
                    self.slider.value = st["decision"] + 1
                finally:
                    self._syncing = False
        self._player = None
        self.sync()

    def stop_playing(self) -> None:
        self._play_stop.set()
        player = self._player
        if player is not None and player is not threading.current_thread():
            player.join(5.0)

    def back_to_live(self) -> None:
        self.stop_playing()
        self.session.live()
        self.sync()

    def _on_export(self, event: Any) -> None:
        client = getattr(event, "client", None)
        st = self.session.snapshot()["replay"]
        if st is None:
            raise SessionError("open a recording first")
        if client is None:
            raise SessionError("the download needs a browser")
        threading.Thread(target=self._export, args=(st["path"], client), daemon=True).start()

    def _export(self, path: str, client: Any) -> None:
        import tempfile

        from lab.server.export import export_recording

        try:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / (Path(path).stem + ".html")
                export_recording(path, out)
                client.send_file_download(out.name, out.read_bytes())
        except Exception as e:  # shown to the client who asked
            client.add_notification("Export failed", f"{type(e).__name__}: {e}", color="red")

    # -- pushing -------------------------------------------------------------------------------
    def sync(self) -> None:
        """Buttons and the status line after any change."""
        st = self.session.snapshot()["replay"]
        playing = self._player is not None and self._player.is_alive()
        with self._lock:
            on = st is not None
            self.slider.disabled = not on
            self.play_btn.disabled = not on or playing
            self.pause_btn.disabled = not playing
            self.live_btn.disabled = not on
            self.export_btn.disabled = not on
            if on:
                self.status_md.content = (
                    f"**Replaying** {text(st['name'])}: decision {st['decision']}/"
                    f"{st['decisions']} ({text(st['agent'])}). Live stepping is paused: "
                    "*Back to live* returns."
                )
            else:
                self.status_md.content = "Live: the current episode is shown."
