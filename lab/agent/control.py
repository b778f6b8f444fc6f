"""`TrainControl`: pause / resume / stop a training loop running in another thread."""

from __future__ import annotations

import threading
from typing import Any


class TrainControl:
    """Thread-safe switches and a status snapshot shared by `fit` and its owner (the server).

    `fit` calls `wait_if_paused()` between steps and stops when `stopped`; it reports progress
    through `report(...)`. Any thread may call pause(), resume(), stop() and status().
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._running = threading.Event()
        self._running.set()
        self._stopped = threading.Event()
        self._status: dict[str, Any] = {
            "state": "idle",
            "progress": 0.0,
            "env_steps": 0,
            "updates": 0,
            "metrics": {},
        }

    def pause(self) -> None:
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def stop(self) -> None:
        self._stopped.set()
        self._running.set()  # wake a paused loop so it can exit

    @property
    def paused(self) -> bool:
        return not self._running.is_set() and not self._stopped.is_set()

    @property
    def stopped(self) -> bool:
        return self._stopped.is_set()

    def wait_if_paused(self, timeout: float | None = None) -> bool:
        """Block while paused (up to timeout s); returns True if training may go on."""
        if self.paused:
            self._set(state="paused")
            self._running.wait(timeout)
            if not self.stopped and not self.paused:
                self._set(state="running")
        return not self.stopped and not self.paused

    def report(self, **fields: Any) -> None:
        """Called by the training loop: progress, env_steps, updates, metrics, state ..."""
        self._set(**fields)

    def _set(self, **fields: Any) -> None:
        with self._lock:
            if "metrics" in fields:
                merged = dict(self._status.get("metrics", {}))
                merged.update(fields.pop("metrics"))
                self._status["metrics"] = merged
            self._status.update(fields)

    def status(self) -> dict:
        """A copy: state ("idle"|"running"|"paused"|"stopped"|"finished"), progress [0, 1],
        env_steps, updates, metrics (latest scalars), plus paused/stopped flags."""
        with self._lock:
            out = dict(self._status)
            out["metrics"] = dict(out.get("metrics", {}))
        out["paused"] = self.paused
        out["stopped"] = self.stopped
        if self.stopped and out["state"] in ("running", "paused"):
            out["state"] = "stopped"
        return out
