"""Which episode controls a view offers, derived from a snapshot alone.

One pure function decides for every view (the page, tests, scripts), so the buttons can
never disagree with the session: the view applies `button_states` to every snapshot it
pushes, whatever change caused it.

States, first match wins:
  replaying  a recording is shown: live stepping waits for "Back to live";
  over       the episode has ended: only Reset starts another;
  running    the run loop steps in the background: only Pause (and Reset) act;
  ready      live, idle, episode going on: Step, Run, teleop and Reset.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

STATES = ("ready", "running", "over", "replaying")
BUTTONS = ("reset", "step", "run", "pause", "teleop")

_ENABLED: dict[str, frozenset[str]] = {
    "ready": frozenset({"reset", "step", "run", "teleop"}),
    "running": frozenset({"reset", "pause"}),
    "over": frozenset({"reset"}),
    "replaying": frozenset(),
}


def episode_state(snap: Mapping[str, Any]) -> str:
    """One of `STATES` for a `Session.snapshot()` (or `summary()` plus ``replay``)."""
    if snap.get("replay") is not None:
        return "replaying"
    if snap["done"]:
        return "over"
    if snap["running"]:
        return "running"
    return "ready"


def button_states(snap: Mapping[str, Any]) -> dict[str, bool]:
    """``{button: enabled}`` for every name in `BUTTONS` ("teleop" stands for W/A/D)."""
    enabled = _ENABLED[episode_state(snap)]
    return {name: name in enabled for name in BUTTONS}
