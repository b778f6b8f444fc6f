"""`Runner`: one background loop's lifecycle, as a small state machine under one lock.

States: idle (no thread) -> running (a started thread) -> stopping (asked to stop, not yet
gone) -> idle. A thread is published only once it has started, and every read of it is under
the lock, so `stop` from any thread never meets a thread that is not started yet, and two
`start`s never run two loops. The loop counts as ended once its body has returned, before
``on_exit`` runs: a listener that `on_exit` tells reads ``running`` False, so a view never shows
a loop that is already over as running.
"""

from __future__ import annotations

import threading
from collections.abc import Callable


class Runner:
    """Runs ``body(stop)`` in a daemon thread named `name` until it returns; ``stop`` is a
    `threading.Event` the body polls (and waits on between its steps)."""

    def __init__(self, name: str, body: Callable[[threading.Event], None],
                 on_exit: Callable[[], None] | None = None):
        self._name, self._body, self._on_exit = name, body, on_exit
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._ended = threading.Event()  # set once the current thread's body has returned

    @property
    def running(self) -> bool:
        with self._lock:
            return (self._thread is not None and self._thread.is_alive()
                    and not self._ended.is_set())

    @property
    def stopping(self) -> bool:
        with self._lock:
            return self._thread is not None and self._stop.is_set()

    def start(self) -> bool:
        """Start the loop; False (nothing started) when one is running already."""
        with self._lock:
            if self._thread is not None and self._thread.is_alive() \
                    and not self._ended.is_set():
                return False
            stop, ended = threading.Event(), threading.Event()
            thread = threading.Thread(target=self._main, args=(stop, ended), name=self._name,
                                      daemon=True)
            thread.start()
            self._thread, self._stop, self._ended = thread, stop, ended
            return True

    def _main(self, stop: threading.Event, ended: threading.Event) -> None:
        try:
            self._body(stop)
        finally:
            with self._lock:  # waits until `start` has published this thread
                ended.set()
            if self._on_exit is not None:
                self._on_exit()

    def stop(self, timeout: float = 30.0) -> bool:
        """Ask the loop to stop and wait up to `timeout` s for it (not when called from the
        loop itself); True once no loop runs."""
        with self._lock:
            thread = self._thread
            if thread is None:
                return True
            self._stop.set()
        if thread is not threading.current_thread():
            thread.join(timeout)
        with self._lock:
            if self._thread is thread and (not thread.is_alive() or self._ended.is_set()):
                self._thread = None
            return self._thread is None
