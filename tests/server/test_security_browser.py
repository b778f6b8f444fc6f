"""The access policy against a real Chromium: the token URL hands the page its cookie and the
page connects; without it the browser gets the refusal; a page of another origin cannot open
the lab's websocket (cross-site websocket hijacking)."""

from __future__ import annotations

import http.server
import threading
import time
from pathlib import Path

import pytest
import viser

from lab.server.security import NEEDS_TOKEN
from tests.browser.helpers import CHROMIUM, FLAGS

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "browser-test-token-0123"


@pytest.fixture(scope="module")
def tokened(tmp_path_factory):
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    from lab.baselines import FrontierAgent
    from lab.server import start
    from lab.session import Session

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("LAB_HOME", str(tmp_path_factory.mktemp("lab_home")))
        session = Session(agent=FrontierAgent(10), goals=10, seed=2)
        lab = start(session, host="127.0.0.1", port=0, token=TOKEN)
        yield lab
        session.close()
        lab.stop()


@pytest.fixture(scope="module")
def browser(tokened):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()


def _clients_after(lab, n: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(lab.server.get_clients()) > n:
            return True
        time.sleep(0.1)
    return False


def test_the_token_url_connects_and_a_bare_url_is_refused(tokened, browser):
    n = len(tokened.server.get_clients())
    context = browser.new_context()
    page = context.new_page()
    page.goto(tokened.url)  # ?token=...: the page's websocket then carries the cookie
    page.get_by_role("button", name="Step", exact=True).wait_for(timeout=90_000)
    assert _clients_after(tokened, n, 30)
    context.close()

    fresh = browser.new_context()  # no cookie
    page = fresh.new_page()
    response = page.goto(f"http://127.0.0.1:{tokened.port}/")
    assert response.status == 403 and NEEDS_TOKEN in page.content()
    fresh.close()


class _EvilPage(http.server.BaseHTTPRequestHandler):
    lab_port = 0

    def do_GET(self):
        body = f"""<html><body><script>
        const ws = new WebSocket("ws://127.0.0.1:{self.lab_port}/?token={TOKEN}",
                                 ["viser-v{viser.__version__}"]);
        ws.onopen = () => {{ document.title = "opened"; }};
        ws.onerror = () => {{ document.title = "refused"; }};
        </script></body></html>""".encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


def test_a_page_of_another_origin_cannot_open_the_websocket(tokened, browser):
    # even a page that knows the token: its Origin is not the lab's
    _EvilPage.lab_port = tokened.port
    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _EvilPage)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    try:
        n = len(tokened.server.get_clients())
        page = browser.new_page()
        page.goto(f"http://127.0.0.1:{evil.server_address[1]}/")
        page.wait_for_function("document.title !== ''", timeout=60_000)
        assert page.title() == "refused"
        assert not _clients_after(tokened, n, 2)
        page.close()
    finally:
        evil.shutdown()
        evil.server_close()
