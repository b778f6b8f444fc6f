"""Many threads calling the public Session API at random, for a bounded time: nothing but the
documented SessionError escapes, and the session ends in a consistent state."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from lab.baselines import FrontierAgent
from lab.session import Session, SessionError

THREADS = 4
SECONDS = 12.0


def _plan_png() -> bytes:
    img = np.full((80, 120), 255, np.uint8)
    cv2.rectangle(img, (0, 0), (119, 79), 0, 3)
    return cv2.imencode(".png", img)[1].tobytes()


def _calls(s: Session, rng: np.random.Generator, png: bytes) -> list:
    race_agents = ["frontier", "random"]

    def race_op(name):
        def op():
            race = s.race
            if race is not None:
                getattr(race, name)()
        return op

    return [
        lambda: s.step(),
        lambda: s.step(goal=int(rng.integers(100))),
        lambda: s.run(speed=20),
        lambda: s.pause(),
        lambda: s.reset(seed=int(rng.integers(5))),
        lambda: s.teleop(["left", "right", "forward"][int(rng.integers(3))]),
        lambda: s.set_speed(float(rng.uniform(0.5, 20))),
        lambda: s.snapshot(),
        lambda: s.summary(),
        lambda: s.start_race(race_agents, mode="step"),
        lambda: s.stop_race(),
        race_op("run"),
        race_op("pause"),
        race_op("step"),
        lambda: s.import_scene(f"stress{int(rng.integers(3))}.png", png),
    ]


@pytest.mark.slow
def test_threads_calling_the_api_at_random_raise_only_session_errors(tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path))
    png = _plan_png()
    unexpected: list[str] = []
    counts = {"ok": 0, "refused": 0}
    lock = threading.Lock()
    with Session("studio", agent=FrontierAgent(10), seed=0,
                 env_kwargs={"max_steps": 200}) as s:
        deadline = time.monotonic() + SECONDS

        def worker(k: int) -> None:
            rng = np.random.default_rng(k)
            calls = _calls(s, rng, png)
            while time.monotonic() < deadline:
                op = calls[int(rng.integers(len(calls)))]
                try:
                    op()
                    outcome = "ok"
                except SessionError:
                    outcome = "refused"
                except Exception as e:  # anything else is a bug
                    with lock:
                        unexpected.append(f"{type(e).__name__}: {e}")
                    continue
                with lock:
                    counts[outcome] += 1

        threads = [threading.Thread(target=worker, args=(k,)) for k in range(THREADS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(SECONDS + 60)
        assert not any(t.is_alive() for t in threads), "a caller hung"
        assert unexpected == [], unexpected[:5]
        assert counts["ok"] > 20, counts
        # consistent at the end: paused, no race, a readable snapshot of a live episode
        s.pause()
        s.stop_race()
        assert not s.running and s.race is None
        snap = s.snapshot()
        assert snap["replay"] is None and snap["steps"] >= 0
        assert not s.summary()["done"] or snap["steps"] > 0
    alive = [t.name for t in threading.enumerate() if t.name in ("lab-run", "lab-race")]
    assert alive == [], alive


def test_a_runner_stopped_from_another_thread_while_it_starts_never_fails():
    """The lifecycle the run loop and the race share: start and stop hammered from two
    threads; no "cannot join thread before it is started", and it ends stopped."""
    from lab.session.runner import Runner

    def body(stop):
        stop.wait(0.001)

    r = Runner("probe", body)
    errors = []

    def hammer(fn):
        try:
            for _ in range(300):
                fn()
        except Exception as e:
            errors.append(repr(e))

    threads = [threading.Thread(target=hammer, args=(r.start,)),
               threading.Thread(target=hammer, args=(r.stop,)),
               threading.Thread(target=hammer, args=(r.stop,))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == []
    assert r.stop() and not r.running
