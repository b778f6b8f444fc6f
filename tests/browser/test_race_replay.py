"""The Race and Replay tabs in a real Chromium: two robots and two curves; the slider scrubs."""

from __future__ import annotations

import numpy as np
import pytest

from tests.browser.helpers import browser_page, open_tab, serve, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from lab.baselines import FrontierAgent

    with serve(tmp_path_factory.mktemp("lab_home"), "studio", agent=FrontierAgent(10), seed=0,
               env_kwargs={"max_steps": 150}) as lab:
        yield lab


@pytest.fixture(scope="module")
def page(served):
    with browser_page(served) as pg:
        yield pg


def test_race_tab_shows_two_robots_and_two_curves(served, page, tmp_path):
    session = served.session
    open_tab(page, "Race")
    page.get_by_role("button", name="Start race").click()
    wait_for(lambda: session.race is not None, 60, "the race")
    page.get_by_role("button", name="Step race").click()
    wait_for(lambda: session.race.lanes[0].episode.decisions >= 1, 60, "the race step")
    page.get_by_role("button", name="Step race").click()
    wait_for(lambda: sum(ln.episode.decisions for ln in session.race.lanes) >= 3, 60, "tick 2")
    # both curves, named after their agents, in the page's plot legend
    page.locator("text.legendtext", has_text="A frontier").first.wait_for(timeout=30_000)
    page.locator("text.legendtext", has_text="B random").first.wait_for(timeout=30_000)
    page.get_by_text("B random:", exact=False).first.wait_for(timeout=30_000)
    layer = served.app.race_panel.race_layer
    snap = session.race.snapshot()
    for i in range(2):  # both racers drawn where their own episodes put them
        assert layer.robots[i].visible
        np.testing.assert_allclose(
            layer.robots[i].position[:2], snap["lanes"][i]["pose"][:2], atol=1e-5
        )
    assert not np.allclose(snap["lanes"][0]["pose"], snap["lanes"][1]["pose"])
    page.screenshot(path=str(tmp_path / "race.png"))
    session.stop_race()


def test_replay_slider_moves_the_robot_back(served, page, tmp_path):
    session = served.session
    start = session.snapshot()["pose"]
    while not session.summary()["done"]:
        session.step()
    end = session.snapshot()["pose"]
    assert not np.allclose(start[:2], end[:2])
    open_tab(page, "Replay")
    page.get_by_role("button", name="Refresh list").click()
    page.get_by_role("button", name="Open recording").click()
    wait_for(lambda: session.replaying, 30, "the replay")
    page.get_by_text("Replaying", exact=True).first.wait_for(timeout=30_000)
    slider = page.get_by_role("slider").filter(visible=True).first
    slider.focus()
    slider.press("Home")  # the timeline's first decision
    wait_for(lambda: session.snapshot()["replay"]["decision"] == 0, 30, "the seek to decision 0")
    robot = served.app.layer.robot.position
    np.testing.assert_allclose(robot[:2], start[:2], atol=1e-5)
    page.get_by_text("decision 0/", exact=False).first.wait_for(timeout=30_000)
    page.screenshot(path=str(tmp_path / "replay.png"))
    page.get_by_role("button", name="Back to live").click()
    wait_for(lambda: not session.replaying, 30, "back to live")
    assert not page.errors, page.errors
