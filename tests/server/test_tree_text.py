"""The Tree tab's pure parts, on hand-made trees: the best child's tie-break, the agent's
chosen child, and the imagined area clipped to the scene."""

from __future__ import annotations

import numpy as np

from lab.server.tree_panel import (
    BEST_CHILD_NOTE,
    CHOICE_MARK,
    child_label,
    children_by_visits,
    chosen_child,
    explored_line,
    node_from_label,
)


def tree() -> dict[str, np.ndarray]:
    # root 0; children 1, 2, 3 (goals 7, 4, 9) with visits 3, 3, 1; 4 under 1; 5 never created
    return {
        "parent": np.array([-1, 0, 0, 0, 1, -1]),
        "action": np.array([-1, 7, 4, 9, 2, -1]),
        "visits": np.array([8, 3, 3, 1, 2, 0]),
        "q": np.array([0.0, 0.2, 0.5, 0.9, 0.1, 0.0]),
        "prior": np.full(6, 0.1),
        "reward": np.zeros(6),
        "depth": np.array([0, 1, 1, 1, 2, 0]),
    }


def test_best_child_is_most_visited_then_higher_q():
    # 1 and 2 tie on visits: 2 has the higher Q; 3 has the best Q but fewer visits
    assert children_by_visits(tree(), 0) == [2, 1, 3]
    assert children_by_visits(tree(), 1) == [4]
    assert "most" in BEST_CHILD_NOTE and "higher Q" in BEST_CHILD_NOTE


def test_the_agents_choice_is_the_root_child_of_its_goal():
    t = tree()
    assert chosen_child(t, 7) == 1  # not the best child: visits tie, Q lower
    assert chosen_child(t, 2) is None  # goal 2 is only a grandchild's
    assert chosen_child(t, None) is None
    label = child_label(t, 1, 10, chosen=1)
    assert label.endswith(CHOICE_MARK) and node_from_label(label) == 1
    assert CHOICE_MARK not in child_label(t, 2, 10, chosen=1)


def test_imagined_area_is_clipped_to_the_explorable_area():
    assert explored_line(40.0, 75.0) == "imagined explored: 40.0 m² of 75.0 m² explorable"
    line = explored_line(112.2, 75.0)
    assert line.startswith("imagined explored: 75.0 m² of 75.0 m² explorable")
    assert "the model's raw estimate: 112.2 m²" in line
