"""The episode buttons follow the session's state: one pure function, and the run loop's end
is seen as "not running" by the listeners it tells."""

from __future__ import annotations

import threading

import pytest

from lab.session.controls import BUTTONS, STATES, button_states, episode_state


def snap(*, running=False, done=False, replay=None) -> dict:
    return {"running": running, "done": done, "replay": replay}


def enabled(s: dict) -> set[str]:
    return {k for k, v in button_states(s).items() if v}


def test_ready_offers_step_run_teleop_and_reset_not_pause():
    assert episode_state(snap()) == "ready"
    assert enabled(snap()) == {"reset", "step", "run", "teleop"}


def test_running_offers_pause_and_reset_only():
    assert episode_state(snap(running=True)) == "running"
    assert enabled(snap(running=True)) == {"pause", "reset"}


def test_after_pause_run_is_back_and_pause_is_off():
    paused = button_states(snap(running=False))
    assert paused["run"] and paused["step"] and not paused["pause"]


@pytest.mark.parametrize("running", [False, True])
def test_episode_over_leaves_only_reset(running):
    # the loop may still be finishing its last decision when the episode ends
    s = snap(done=True, running=running)
    assert episode_state(s) == "over"
    assert enabled(s) == {"reset"}


@pytest.mark.parametrize("done", [False, True])
def test_replaying_offers_no_live_control(done):
    s = snap(done=done, replay={"name": "x.npz"})
    assert episode_state(s) == "replaying"
    assert enabled(s) == set()


def test_every_state_names_every_button():
    for s in (snap(), snap(running=True), snap(done=True), snap(replay={})):
        assert set(button_states(s)) == set(BUTTONS)
        assert episode_state(s) in STATES


def test_the_run_loops_end_is_not_running_for_its_listeners(frontier_session):
    """Pause and the episode's end both tell the listeners after `running` turned False."""
    s = frontier_session
    s.reset(seed=3)
    seen: list[bool] = []
    ended = threading.Event()

    def listener(kind: str) -> None:
        if kind == "run" and not s.running and seen:
            ended.set()
        if kind == "run":
            seen.append(s.running)

    unsubscribe = s.subscribe(listener)
    try:
        s.run(speed=20.0)
        s.pause()
        assert ended.wait(30) and seen[-1] is False
        assert button_states(s.snapshot())["run"] and not button_states(s.snapshot())["pause"]
    finally:
        unsubscribe()
