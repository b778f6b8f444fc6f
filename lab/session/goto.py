"""Go there: a hand-picked goal cell that the session keeps over decisions until the robot
reaches it or gives it up, instead of for one decision.

Pure: `follow` takes the goal being followed and how the last decision ended (the env's
``end_reason``) and says whether to keep it. A decision that ran out of its steps on the way
("steps") keeps the goal; one that reached it ends the trip; one that was blocked, stuck or
found no path, the episode's end, or `MAX_DECISIONS` decisions without arriving abandon it.
"""

from __future__ import annotations

import dataclasses

MAX_DECISIONS = 8  # 200 steps at 25 a decision: farther than any cell of a flat
ON_THE_WAY = frozenset({"steps"})
REACHED = "reached"


@dataclasses.dataclass(frozen=True)
class Target:
    """The goal cell being followed and the decisions spent on it so far."""

    goal: int
    decisions: int = 0


def follow(target: Target, end_reason: str | None,
           max_decisions: int = MAX_DECISIONS) -> tuple[Target | None, str]:
    """After one decision towards ``target`` -> (the target to keep, or None; a one-line
    note for the page)."""
    spent = Target(target.goal, target.decisions + 1)
    if end_reason == REACHED:
        return None, f"reached goal {target.goal} in {spent.decisions} decision(s)"
    if end_reason in ON_THE_WAY and spent.decisions < max_decisions:
        return spent, f"going to goal {target.goal} (decision {spent.decisions})"
    why = (f"not reached in {spent.decisions} decisions" if end_reason in ON_THE_WAY
           else str(end_reason or "no end reason"))
    return None, f"gave up goal {target.goal}: {why}"
