"""Shared by the browser tests: Debian's Chromium, its flags, and waiting on conditions."""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Software WebGL paints every frame of an open page on the CPU, beside the other test worker:
# a smaller page costs the suite less. The README's pictures are taken at SCREENSHOT_VIEWPORT.
VIEWPORT = {"width": 1024, "height": 640}
SCREENSHOT_VIEWPORT = {"width": 1440, "height": 900}
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
POLL_S = 0.1


def wait_for(cond, timeout=30.0, what="condition"):
    """Poll ``cond()`` until it is true; AssertionError naming `what` after `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(POLL_S)
    raise AssertionError(f"timed out waiting for {what}")


def open_tab(page, name: str) -> None:
    """Click the page's tab `name` and wait until it is the selected one."""
    tab = page.get_by_role("tab", name=name)
    tab.click(timeout=60_000)
    wait_for(lambda: tab.get_attribute("aria-selected") == "true", 30, f"the {name} tab")


def canvas_pixels(page) -> np.ndarray:
    """The page's first canvas as ``[H, W, 3] int16`` (BGR)."""
    import cv2

    box = page.locator("canvas").first.bounding_box()
    # an element screenshot would wait for the (animated) canvas to rest
    png = page.screenshot(clip=box, timeout=120_000)
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(np.int16)


def changed(a: np.ndarray, b: np.ndarray, level: int = 40) -> int:
    """How many pixels differ by more than `level` in some channel."""
    return int((np.abs(a - b).max(axis=-1) > level).sum())


def wait_until_settled(page, timeout=60.0, what="the view", since: np.ndarray | None = None,
                       quiet: int = 2) -> np.ndarray:
    """The canvas once `quiet` consecutive polls show the same picture (and, with `since`,
    one that differs from it): the messages have arrived and the view has re-rendered."""
    deadline = time.monotonic() + timeout
    last, same = canvas_pixels(page), 0
    moved = since is None or changed(last, since) > 20
    while time.monotonic() < deadline:
        time.sleep(0.25)
        now = canvas_pixels(page)
        same = same + 1 if changed(now, last, 8) <= 5 else 0
        moved = moved or since is None or changed(now, since) > 20
        last = now
        if moved and same >= quiet:
            return now
    raise AssertionError(f"timed out waiting for {what} to settle")


@contextlib.contextmanager
def serve(home: Path, *args, server_kw: dict | None = None, **session_kw) -> Iterator:
    """The page on loopback (`lab.server.start`) over ``Session(*args, **session_kw)``, with
    ``LAB_HOME`` pointed at `home` while it runs; skips the module without Chromium."""
    import pytest

    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    from lab.server import start
    from lab.session import Session

    old = os.environ.get("LAB_HOME")
    os.environ["LAB_HOME"] = str(home)
    session = Session(*args, **session_kw)
    lab = start(session, host="127.0.0.1", port=0, **(server_kw or {}))
    try:
        yield lab
    finally:
        session.close()
        lab.stop()
        if old is None:
            os.environ.pop("LAB_HOME", None)
        else:
            os.environ["LAB_HOME"] = old


def open_page(browser, served, viewport: dict = VIEWPORT):
    """A new page of `browser` on the served lab, once its controls show and its first camera
    message has reached the server; page errors collect in ``page.errors``."""
    n = len(served.server.get_clients())
    pg = browser.new_page(viewport=viewport)
    # software WebGL on a loaded 2-core machine: a click or screenshot can wait many seconds
    # for a stable frame
    pg.set_default_timeout(90_000)
    pg.errors = []
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    pg.goto(served.url)
    pg.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
    wait_for(lambda: len(served.server.get_clients()) > n, 30, "the browser's first camera message")
    # the headless browser's "software WebGL" notice may sit over the controls
    pg.add_style_tag(content="#webgl-software-rendering { display: none !important; }")
    return pg


@contextlib.contextmanager
def browser_page(served, viewport: dict = VIEWPORT) -> Iterator:
    """Chromium with one `open_page` on the served lab, closed afterwards."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            yield open_page(browser, served, viewport)
        finally:
            browser.close()
