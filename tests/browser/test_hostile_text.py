"""Data shown on the page is text, never markup: a hostile agent name and a shared
recording's fields reach a real browser as the characters they hold, and no script in them
runs (every such value goes through `lab.server.markup`, error messages included)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.browser.helpers import CHROMIUM, FLAGS, VIEWPORT, open_tab, serve, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]

INJECTED = 'iframe[srcdoc], img[src="x"], a[href^="javascript"]'  # what HOSTILE would add
HOSTILE = ('<img src=x onerror="window.__pwned=(window.__pwned||0)+1">'
           '<iframe srcdoc="<script>parent.__pwned=1</script>"></iframe>[link](javascript:x)')


class _Named:
    """The frontier agent under a hostile name."""

    def __init__(self):
        from lab.baselines import FrontierAgent

        self.inner, self.goals, self.name = FrontierAgent(10), 10, HOSTILE

    def reset(self, obs, info, seed=None):
        self.inner.reset(obs, info, seed)

    def act(self, obs, info):
        return self.inner.act(obs, info)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serve(tmp_path_factory.mktemp("lab_home"), "studio", agent=_Named(), goals=10, seed=0,
               env_kwargs={"max_steps": 60}) as lab:
        yield lab


def _hostile_recording(folder: Path) -> Path:
    """A real recording whose agent field (what a shared file tells the page) is hostile."""
    from tests.fuzz.recordings import _meta, _with_meta, npz_bytes, seed_arrays

    arrays = seed_arrays()
    meta = _meta(arrays)
    meta["agent"] = HOSTILE[:120]
    path = folder / "shared-0-x-20261224-000000.npz"
    path.write_bytes(npz_bytes(_with_meta(arrays, meta)))
    return path


def test_hostile_text_is_shown_as_text_and_runs_nothing(served, tmp_path):
    from playwright.sync_api import sync_playwright

    session = served.session
    session.step()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.set_default_timeout(90_000)
            page.goto(served.url)
            page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)

            def body() -> str:
                return page.locator("body").inner_text()

            wait_for(lambda: HOSTILE[:60] in body(), 60, "the agent's name as text")
            # a shared recording's fields, in the Explore and Replay status lines
            rec = _hostile_recording(tmp_path)
            session.open_recording(rec)
            open_tab(page, "Replay")
            wait_for(lambda: "Replaying" in body() and HOSTILE[:60] in body(), 60,
                     "the recording's agent as text")
            session.live()
            pwned = page.evaluate("window.__pwned")
            injected = page.evaluate(f"document.querySelectorAll({json.dumps(INJECTED)}).length")
            assert pwned is None and injected == 0, (pwned, injected)
        finally:
            browser.close()


def test_the_markup_helper_escapes_what_markdown_and_html_would_read():
    from lab.server.markup import plot_text, text

    shown = text(HOSTILE)
    assert "<" not in shown and ">" not in shown and "](" not in shown
    assert text("cosy-flat") == "cosy\\-flat" and text("a\nb") == "a b"
    assert len(text("x" * 1000)) <= 200
    assert plot_text("<b>A</b> frontier") == "&lt;b&gt;A&lt;/b&gt; frontier"
    assert shown.count("&lt;") == 5
