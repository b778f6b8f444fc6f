"""In a real Chromium: the Explore tab's buttons follow the session through run, pause, the
episode's end and a replay (the page applies `lab.session.controls.button_states`)."""

from __future__ import annotations

import pytest

from tests.browser.helpers import browser_page, open_tab, serve, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]

EPISODE_BUTTONS = ("Reset", "Step", "Run", "Pause")


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """The page over a frontier session whose episodes end after 300 steps (12 decisions)."""
    from lab.baselines import FrontierAgent

    with serve(tmp_path_factory.mktemp("lab_home"), agent=FrontierAgent(10), goals=10, seed=2,
               env_kwargs={"max_steps": 300}) as lab:
        yield lab


@pytest.fixture(scope="module")
def page(served):
    with browser_page(served) as pg:
        yield pg


def button(page, name: str):
    return page.get_by_role("button", name=name, exact=True)


def enabled(page) -> dict[str, bool]:
    return {name: button(page, name).is_enabled() for name in EPISODE_BUTTONS}


def wait_buttons(page, expected: dict[str, bool], what: str) -> None:
    wait_for(lambda: enabled(page) == expected, 30, f"the buttons {what}: {expected}")


def test_buttons_through_run_pause_episode_over_and_replay(served, page):
    from lab.session import MAX_SPEED

    session, app = served.session, served.app
    wait_buttons(page, {"Reset": True, "Step": True, "Run": True, "Pause": False}, "at the start")
    app.speed.value = 0.5  # slow enough to pause mid-episode
    wait_for(lambda: app.speed.value == 0.5, 10, "the slow speed")
    button(page, "Run").click()
    wait_for(lambda: session.running, 30, "the run loop")
    wait_buttons(page, {"Reset": True, "Step": False, "Run": False, "Pause": True}, "running")
    button(page, "Pause").click()
    wait_for(lambda: not session.running, 30, "the pause")
    assert not session.summary()["done"], session.summary()
    wait_buttons(page, {"Reset": True, "Step": True, "Run": True, "Pause": False}, "paused")

    app.speed.value = MAX_SPEED  # on to the episode's end
    wait_for(lambda: app.speed.value == MAX_SPEED, 10, "the top speed")
    button(page, "Run").click()
    wait_for(lambda: session.summary()["done"], 120, "the episode's end")
    wait_buttons(page, {"Reset": True, "Step": False, "Run": False, "Pause": False},
                 "after the episode's end")

    wait_for(lambda: session.last_recording is not None, 30, "the episode's recording")
    open_tab(page, "Replay")
    wait_for(lambda: not button(page, "Open recording").is_disabled(), 30, "the recording list")
    button(page, "Open recording").click()
    wait_for(lambda: session.replaying, 30, "the replay")
    open_tab(page, "Explore")
    wait_buttons(page, {"Reset": False, "Step": False, "Run": False, "Pause": False}, "replaying")
    open_tab(page, "Replay")
    button(page, "Back to live").click()
    wait_for(lambda: not session.replaying, 30, "live again")
    open_tab(page, "Explore")
    wait_buttons(page, {"Reset": True, "Step": False, "Run": False, "Pause": False},
                 "live again, the episode over")
    button(page, "Reset").click()
    wait_buttons(page, {"Reset": True, "Step": True, "Run": True, "Pause": False},
                 "after Reset")
