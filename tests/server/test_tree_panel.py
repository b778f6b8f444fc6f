"""The Tree tab, headless: walk down a branch and back through the page's own widgets."""

from __future__ import annotations

import numpy as np
import pytest

from lab.server.tree_panel import (
    LEAF,
    NO_CHILD,
    branch,
    children_by_visits,
    draw_goal_cell,
    node_from_label,
)
from lab.session import Session, SessionError

nts = pytest.importorskip("lab.nts")

pytestmark = pytest.mark.slow

_SMALL = nts.PRESETS["small"]
# A tiny untrained NTS; sequential halving over 4 considered actions with 8 simulations visits
# the root children 3, 3, 1 and 1 times, so the tree has depth >= 2 to walk, in visit order.
TINY = {
    "name": "small",
    "num_simulations": 8,
    "max_considered": 4,
    "hidden_channels": 8,
    "repr_channels": [8] * len(_SMALL.repr_channels),
    "dynamics_blocks": 1,
    "slam_channels": [8] * len(_SMALL.slam_channels),
    "head_channels": 4,
    "warm_start_steps": 0,
}


@pytest.fixture(autouse=True)
def lab_home(tmp_path, monkeypatch):
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab_home"))


@pytest.fixture(scope="module")
def lab():
    from lab.scenes import SMALL_SCENE
    from lab.server import start

    agent = nts.make_agent(config=TINY, goals=10)
    session = Session(SMALL_SCENE, agent=agent, goals=10, seed=0)
    served = start(session, host="127.0.0.1", port=0, image_hz=50.0)
    served.notes = []
    served.app.notify = lambda client, title, body, error=False: served.notes.append(
        (title, body, error)
    )
    yield served
    session.close()
    served.stop()


def test_before_the_first_decision_the_predicted_panel_waits(lab):
    from lab.baselines import FrontierAgent
    from lab.scenes import SMALL_SCENE
    from lab.server import start

    lab.session.reset(seed=0)  # an NTS agent before its first decision of the episode
    assert lab.session.snapshot()["predicted_map"] is None
    assert lab.app._no_prediction_note() == "waiting for the first decision"
    session = Session(SMALL_SCENE, agent=FrontierAgent(10), goals=10, seed=0)
    served = start(session, host="127.0.0.1", port=0)
    try:
        assert served.app._no_prediction_note() == "no SLAM head (baseline agent)"
    finally:
        session.close()
        served.stop()


def test_walk_down_a_branch_and_back(lab):
    app, session = lab.app, lab.session
    panel = app.tree
    session.reset(seed=0)
    assert panel.selected is None and panel.up_btn.disabled
    session.step()
    tree = session.snapshot()["tree"]
    assert panel.path == [0] and panel.up_btn.disabled and not panel.best_btn.disabled
    kids = children_by_visits(tree, 0)
    assert len(kids) == 4  # max_considered
    assert list(tree["visits"][kids]) == [3, 3, 1, 1]  # most visited first
    assert panel.child_dd.value == NO_CHILD
    assert [node_from_label(o) for o in panel.child_dd.options[1:]] == kids
    root_map = panel.select(0)["map"]

    # down: choose the second child in the dropdown, as a user would
    panel.child_dd.value = panel.child_dd.options[2]
    assert panel.path == [0, kids[1]]
    assert not panel.up_btn.disabled
    assert "depth 1" in panel.node_md.content and "vs parent" in panel.node_md.content
    decoded = session.decode(kids[1])
    assert not np.allclose(decoded["map"], root_map)  # the imagined map changes along the branch
    assert app.layer.imagined.visible
    np.testing.assert_allclose(app.layer.imagined.position[:2], decoded["pose"][:2], atol=1e-5)
    two = panel.imagined_img.image
    assert two.shape[1] > 1.8 * two.shape[0] * 0.8  # root and child side by side

    # deeper: the most visited grandchild
    grand = children_by_visits(tree, kids[1])
    assert grand, "the tiny search should reach depth 2 under every root child"
    panel.best_btn.value = True
    assert panel.path == [0, kids[1], grand[0]]
    assert panel.path == branch(tree, grand[0])
    assert "depth 2" in panel.node_md.content
    assert not np.array_equal(panel.imagined_img.image, two)

    # up, and up again, then back to the root at once
    panel.up_btn.value = True
    assert panel.path == [0, kids[1]]
    panel.best_btn.value = True
    panel.root_btn.value = True
    assert panel.path == [0] and panel.up_btn.disabled

    # jump anywhere: the branch is filled in
    deepest = int(np.argmax(np.where(tree["visits"] > 0, tree["depth"], -1)))
    label = next(o for o in panel.node_dd.options if o.startswith(f"#{deepest} "))
    panel.node_dd.value = label
    assert panel.path == branch(tree, deepest) and len(panel.path) >= 3
    if not children_by_visits(tree, deepest):
        assert tuple(panel.child_dd.options) == (LEAF,) and panel.best_btn.disabled


def test_bad_moves_are_refused_and_change_nothing(lab):
    app, session = lab.app, lab.session
    session.step()
    panel = app.tree
    assert panel.path == [0]
    lab.notes.clear()
    panel.up_btn.value = True  # at the root
    assert lab.notes[-1][0] == "Tree up refused" and "root" in lab.notes[-1][1]
    assert panel.path == [0]
    with pytest.raises(SessionError, match="never created|integer"):
        panel.select(session.snapshot()["tree"]["parent"].shape[0])
    with pytest.raises(SessionError, match="children, not"):
        panel.down(99)
    assert panel.path == [0]


def test_a_new_decision_restarts_the_walk_at_its_root(lab):
    panel, session = lab.app.tree, lab.session
    session.step()
    panel.best_child()
    assert len(panel.path) == 2
    session.step()
    assert panel.path == [0]
    assert panel.child_dd.value == NO_CHILD


def test_goal_cell_outline_is_drawn_where_the_cell_is():
    img = np.zeros((100, 100, 3), np.uint8)
    out = draw_goal_cell(img, cell=0, goals=10)  # row 0 = lowest y = bottom of the display
    assert out[90:100, 0:10].any() and not out[0:10, 0:10].any()
    out = draw_goal_cell(img, cell=99, goals=10)
    assert out[0:10, 90:100].any() and not out[90:100, 90:100].any()
