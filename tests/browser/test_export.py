"""The exported HTML file, opened from disk with the network off, plays the episode."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.browser.helpers import CHROMIUM, FLAGS, canvas_pixels, changed, wait_for

VIEWPORT = {"width": 800, "height": 500}  # software WebGL: a small canvas screenshots faster

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from pathlib import Path

    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    from lab.baselines import FrontierAgent
    from lab.server.export import export_recording
    from lab.session import Session

    tmp = tmp_path_factory.mktemp("export")
    with Session("studio", agent=FrontierAgent(10), seed=0, env_kwargs={"max_steps": 300}) as s:
        s.set_recording(True)
        while not s.summary()["done"]:
            s.step()
        rec = s.save_recording(tmp / "studio.npz")
    out = export_recording(rec, tmp / "episode.html", viser_dir=tmp / "hosted")
    assert (tmp / "hosted" / "episode.viser").is_file()
    assert (tmp / "hosted" / "client" / "index.html").is_file()
    return Path(out["html"])


def test_exported_html_plays_offline_from_file(exported):
    from playwright.sync_api import sync_playwright

    html = exported.read_text()
    assert (
        "window.__VISER_EMBED_DATA__=" in html and "http://" not in html.split("</head>")[0][-200:]
    )
    errors: list[str] = []
    remote: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            context = browser.new_context(viewport=VIEWPORT, offline=True)
            context.route(
                "**/*",
                lambda route: (
                    route.continue_()
                    if route.request.url.startswith(("file:", "data:", "blob:"))
                    else (remote.append(route.request.url), route.abort())
                ),
            )
            page = context.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(exported.as_uri())
            page.locator("canvas").first.wait_for(timeout=60_000)
            clock = page.locator("input").first  # viser's playback time (seconds)
            # the recording decodes, the scene paints, the robot sets off
            wait_for(lambda: canvas_pixels(page).std() > 5, 60, "the scene to render")
            a, t_a = canvas_pixels(page), float(clock.input_value())
            wait_for(lambda: float(clock.input_value()) != t_a, 30, "the timeline to move")
            wait_for(lambda: changed(a, canvas_pixels(page)) > 20, 30, "the robot to move")
            page.keyboard.press("Space")  # viser's player: space pauses
            stopped: list[float] = []

            def clock_stopped() -> bool:
                stopped.append(float(clock.input_value()))
                return len(stopped) >= 3 and stopped[-1] == stopped[-2] == stopped[-3]

            wait_for(clock_stopped, 30, "the playback to pause")
            c, t_c = canvas_pixels(page), float(clock.input_value())
            time.sleep(1.0)  # the span over which a paused player must stay still
            d, t_d = canvas_pixels(page), float(clock.input_value())
            assert t_c == t_d, "paused playback still advanced"
            assert changed(c, d) <= 5, "paused playback still moved"
        finally:
            browser.close()
    assert not remote, f"the page asked the network for {remote[:3]}"
    assert not errors, errors


def test_exported_html_shows_the_maps_and_the_curve_beside_the_room(exported):
    """The file has no GUI: the maps lie right of the room and the coverage curve left of it,
    in the renderer's colours (the sensor map's unknown grey; the curve, lit, is blue)."""
    from playwright.sync_api import sync_playwright

    from lab.server import render

    def near(img: np.ndarray, rgb) -> np.ndarray:
        return np.abs(img - np.asarray(rgb[::-1], np.int16)).max(axis=-1) <= 12  # BGR

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            page = browser.new_context(viewport=VIEWPORT, offline=True).new_page()
            page.goto(exported.as_uri())
            page.locator("canvas").first.wait_for(timeout=60_000)
            seen: dict[str, int] = {}

            def panels_shown() -> bool:
                img = canvas_pixels(page)
                w = img.shape[1]
                seen["maps"] = int(near(img[:, 2 * w // 3:], render.UNKNOWN_RGB).sum())
                left = img[:, : w // 3]  # the curve's blue, lit: bluer than anything else there
                b, g, r = left[..., 0], left[..., 1], left[..., 2]
                seen["curve"] = int(((b > r + 80) & (b > g + 30)).sum())
                return seen["maps"] > 200 and seen["curve"] > 20

            try:
                wait_for(panels_shown, 90, "the maps and the curve beside the room")
            except AssertionError as e:
                raise AssertionError(f"{e}: matching pixels {seen}") from None
        finally:
            browser.close()
