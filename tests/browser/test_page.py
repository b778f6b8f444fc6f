"""End to end in a real Chromium (Debian's, through Playwright): the page drives the session.

Set LAB_SCREENSHOT_DIR to also save the mid-episode screenshot used by the README (lab.png).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.browser.helpers import (
    CHROMIUM,
    FLAGS,
    SCREENSHOT_VIEWPORT,
    VIEWPORT,
    canvas_pixels,
    open_page,
    open_tab,
    serve,
    wait_for,
    wait_until_settled,
)

# The page's tabs, each pictured in docs/page.md (LAB_SCREENSHOT_DIR retakes them).
TABS = ("Explore", "Tree", "Race", "Replay", "Train", "Help")

pytestmark = [pytest.mark.browser, pytest.mark.slow]



@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from lab.baselines import FrontierAgent

    # The README picture shows the shipped agent; the checks themselves use the quick baseline.
    agent = None if os.environ.get("LAB_SCREENSHOT_DIR") else FrontierAgent(10)
    with serve(tmp_path_factory.mktemp("lab_home"), agent=agent, goals=10, seed=2) as lab:
        yield lab


@pytest.fixture(scope="module")
def browser(served):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()




@pytest.fixture(scope="module")
def page(browser, served):
    pg = open_page(browser, served)
    yield pg
    pg.close()


def coverage_text(page) -> str:
    return page.get_by_text("Coverage:", exact=False).first.inner_text()


def test_step_changes_the_coverage_text(served, page, tmp_path):
    session = served.session
    before = coverage_text(page)
    page.get_by_role("button", name="Step", exact=True).click()
    wait_for(lambda: session.summary()["decisions"] == 1, 30, "the step")
    s = session.summary()
    expected = f"Coverage: {s['coverage_m2']:.1f} m² ({100 * s['coverage_ratio']:.1f} %)"
    wait_for(lambda: coverage_text(page) == expected, 15, "the coverage text")
    assert coverage_text(page) != before
    page.screenshot(path=str(tmp_path / "after_step.png"))


def test_click_on_a_map_cell_sends_the_robot_there(served, page, tmp_path):
    session = served.session
    snap = session.snapshot()
    valid = np.flatnonzero(snap["valid_goals"])
    # a reachable cell at least 1.5 m away, so the robot visibly drives there
    cells = [
        int(k)
        for k in valid
        if np.hypot(*(np.array(session.cell_center(int(k))) - snap["pose"][:2])) > 1.5
    ]
    goal = cells[len(cells) // 2]
    cx, cy = session.cell_center(goal)
    client = next(iter(served.server.get_clients().values()))
    # look straight down at the cell: the ray through the middle of the view meets it
    before = canvas_pixels(page)
    client.camera.position = (cx, cy - 0.05, 10.0)
    client.camera.look_at = (cx, cy, 0.0)
    wait_until_settled(page, what="the view from above the cell", since=before)
    clicked = []
    handle_click = served.app.handle_click
    served.app.handle_click = lambda o, d: clicked.append(handle_click(o, d)) or clicked[-1]
    try:
        canvas = page.locator("canvas").first.bounding_box()
        page.mouse.click(canvas["x"] + canvas["width"] / 2, canvas["y"] + canvas["height"] / 2)
        wait_for(lambda: clicked, 30, "the click's step")
    finally:
        served.app.handle_click = handle_click
    after = session.snapshot()
    assert clicked and after["hand_picked"] and after["goal_cell"] == clicked[0]
    g = session.goals
    assert (
        abs(clicked[0] // g - goal // g) <= 1 and abs(clicked[0] % g - goal % g) <= 1
    )  # the cell under the cursor
    hx, hy = session.cell_center(clicked[0])
    assert np.hypot(hx - after["pose"][0], hy - after["pose"][1]) < np.hypot(
        hx - snap["pose"][0], hy - snap["pose"][1]
    )
    page.screenshot(path=str(tmp_path / "after_click.png"))


def _floor_plan() -> bytes:
    img = np.full((100, 160), 255, np.uint8)
    cv2.rectangle(img, (0, 0), (159, 99), 0, 4)
    cv2.rectangle(img, (60, 30), (80, 50), 0, -1)  # a pillar
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def test_uploads_broken_then_good(served, page, tmp_path):
    session = served.session
    upload = page.locator("input[type=file]").first
    upload.set_input_files(
        files=[{"name": "broken.png", "mimeType": "image/png", "buffer": b"\x89PNG\r\n broken"}]
    )
    page.get_by_text("Upload refused").first.wait_for(timeout=30_000)
    page.screenshot(path=str(tmp_path / "upload_error.png"))
    assert session.scene.name != "broken"
    upload.set_input_files(
        files=[{"name": "student room.png", "mimeType": "image/png", "buffer": _floor_plan()}]
    )
    wait_for(lambda: session.scene.name == "student_room", 60, "the uploaded scene")
    page.get_by_text("Scene imported").first.wait_for(timeout=30_000)
    page.get_by_text("student_room", exact=False).first.wait_for(timeout=30_000)
    page.screenshot(path=str(tmp_path / "uploaded.png"))


def test_mid_episode_screenshot(served, browser, tmp_path):
    """A second browser sees the same episode; a few decisions in, it makes the README picture."""
    from lab.scenes import DEFAULT_SCENE

    session = served.session
    session.reset(scene=DEFAULT_SCENE, seed=2)
    for _ in range(10):
        session.step()
    clients_before = set(served.server.get_clients())
    # the README's size only when its pictures are wanted: a smaller page paints faster
    target = os.environ.get("LAB_SCREENSHOT_DIR")
    pg = open_page(browser, served, SCREENSHOT_VIEWPORT if target else VIEWPORT)
    try:
        s = session.summary()
        expected = f"Coverage: {s['coverage_m2']:.1f} m² ({100 * s['coverage_ratio']:.1f} %)"
        wait_for(lambda: coverage_text(pg) == expected, 30, "the new client's coverage text")
        snap = session.snapshot()
        x0, y0, side = snap["map_frame"]
        new_client = next(
            c for k, c in served.server.get_clients().items() if k not in clients_before
        )
        before = canvas_pixels(pg)
        new_client.camera.position = (x0 + side / 2, y0 - 0.05 * side, 1.15 * side)
        new_client.camera.look_at = (x0 + side / 2, y0 + 0.48 * side, 0.0)
        # throttled images arrive, textures paint (slowly in software WebGL beside another worker)
        wait_until_settled(pg, timeout=240.0, what="the overview", since=before, quiet=4)
        # the headless browser's "software WebGL" notice would cover part of the picture
        pg.add_style_tag(content="#webgl-software-rendering { display: none !important; }")
        wait_for(lambda: not pg.locator("#webgl-software-rendering").is_visible(), 10,
                 "the notice to hide")
        out = tmp_path / "lab.png"
        pg.screenshot(path=str(out))
        shots = [out]
        for name in TABS:  # every tab opens and shows its panel
            open_tab(pg, name)
            shots.append(tmp_path / f"tab-{name.lower()}.png")
            pg.screenshot(path=str(shots[-1]))
        assert all(p.stat().st_size > 20_000 for p in shots)
        if target:
            Path(target).mkdir(parents=True, exist_ok=True)
            for p in shots:
                shutil.copy(p, Path(target) / p.name)
    finally:
        pg.close()
