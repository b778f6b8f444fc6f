"""The live page inside a notebook (02_one_episode.ipynb): served on loopback, it runs in an
IFrame of a page from another origin (Jupyter's), connects, and follows the session that a
notebook cell steps."""

from __future__ import annotations

import functools
import http.server
import re
import threading
from pathlib import Path

import pytest

from tests.browser.helpers import CHROMIUM, FLAGS, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture
def host_page(tmp_path):
    """(serve(html) -> URL of a page with that body on its own loopback port)."""
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0),
        functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path)),
    )
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()

    def serve(html: str) -> str:
        (tmp_path / "notebook.html").write_text(html)
        return f"http://127.0.0.1:{server.server_address[1]}/notebook.html"

    yield serve
    server.shutdown()
    server.server_close()


def test_page_runs_in_an_iframe_of_another_origin(host_page, tmp_path, monkeypatch):
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    from playwright.sync_api import sync_playwright

    from lab.baselines import FrontierAgent
    from lab.server import start
    from lab.session import Session

    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab-home"))
    with Session("studio", agent=FrontierAgent(10), seed=0) as session:
        lab = start(session, host="127.0.0.1", port=0)
        try:
            url = host_page(f'<h1>notebook</h1><iframe src="{lab.url}" width="1000" '
                            'height="600"></iframe>')
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
                try:
                    page = browser.new_page()
                    page.goto(url)
                    wait_for(lambda: len(page.frames) > 1, 60, "the IFrame")
                    frame = page.frames[1]
                    frame.get_by_role("tab", name="Tree").wait_for(timeout=90_000)
                    wait_for(lambda: lab.server.get_clients(), 60, "the page's websocket")
                    frame.get_by_text(re.compile(r"decision 0 ·")).wait_for(timeout=60_000)
                    session.step()  # what the notebook's next cell does
                    frame.get_by_text(re.compile(r"decision 1 ·")).wait_for(timeout=60_000)
                finally:
                    browser.close()
        finally:
            lab.stop()
