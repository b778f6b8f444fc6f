"""The one place where data becomes page markup: every value shown in a markdown element or
a chart label goes through `text` (or `plot_text`), so that a scene name, an agent name, a
file name, a recording's fields or an error message is shown as the characters it holds and
never runs as HTML or markdown (viser renders markdown with raw HTML; Plotly renders a
subset of HTML in its labels)."""

from __future__ import annotations

import html
import re
from typing import Any

MAX_SHOWN_CHARS = 200  # a shown value is cut here: names and messages are one line
_MARKDOWN = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")


def _line(value: Any, limit: int) -> str:
    s = " ".join(str(value).split())  # one line: a newline would start a markdown block
    return s if len(s) <= limit else s[: limit - 1] + "…"


def text(value: Any, limit: int = MAX_SHOWN_CHARS) -> str:
    """`value` as markdown source that renders exactly as its characters (one line, at most
    `limit` of them): HTML special characters become entities, markdown's are escaped."""
    return _MARKDOWN.sub(r"\\\1", html.escape(_line(value, limit), quote=False))


def plot_text(value: Any, limit: int = MAX_SHOWN_CHARS) -> str:
    """`value` for a Plotly title, axis or legend label: HTML special characters escaped."""
    return html.escape(_line(value, limit), quote=False)
