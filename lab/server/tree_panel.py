"""The Tree tab: the last search tree, and a walk from its root down one branch.

The walk starts at the root of every new tree. "Child" lists the current node's children by
visits; choosing one steps down, "Up" steps back, "Best child" follows the most visited child
(ties: the higher Q; the search's principal line), "Root" goes back. The root child the agent
acted on is marked: Gumbel search picks it among the most visited by its score (Gumbel noise
+ prior logit + a transform of Q), and the stale-goal mask may rule a goal out, so it need not
be the best child. A root child's prior is the one the search started from: the network's
times the goal's utility factor (`lab.sim.goal_utility`). At every node the tab shows what the
model imagines there: the SLAM head's map and pose of the last few nodes of the branch side
by side (each with the goal cell whose imagined drive led to it), and the imagined explored
area, clipped to the scene's explorable area (the model's raw estimate is named when it is
larger). `TreePanel.select` and friends are the same walk for tests and scripts.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from lab.server import render
from lab.session import Session, SessionError

NO_NODE = "(no tree yet)"
NO_CHILD = "(choose a child)"
LEAF = "(a leaf: no children)"
TREE_OPTIONS = 60  # nodes listed in the "Jump to node" dropdown
STRIP = 3  # nodes of the branch shown side by side (the selected one last)
GOAL_RGB = (240, 140, 20)
IMAGINED_RGB = (31, 111, 235)


# -- pure helpers ------------------------------------------------------------------------------


def branch(tree: dict[str, np.ndarray], node: int) -> list[int]:
    """Node ids from the root down to ``node`` (``[0, ..., node]``)."""
    parent = tree["parent"]
    path = [int(node)]
    while path[-1] != 0:
        p = int(parent[path[-1]])
        if p < 0 or len(path) > parent.shape[0]:
            raise ValueError(f"node {node} is not connected to the root")
        path.append(p)
    return path[::-1]


BEST_CHILD_NOTE = (
    "**Best child**: the child the search visited most (ties: the higher Q), its principal "
    "line. **agent's choice**: the root child the agent acted on; Gumbel search picks it among "
    "the most visited by its score (Gumbel noise + prior + Q), and the stale-goal mask can rule "
    "a goal out, so it may differ from the best child. At the root, P is the network's prior "
    "times the goal's utility factor (unseen floor in sensor range against the path's cost)."
)
CHOICE_MARK = "· agent's choice"


def children_by_visits(tree: dict[str, np.ndarray], node: int) -> list[int]:
    """The created children of ``node``, most visited first (ties: higher Q, then lower id);
    the first is the "best child"."""
    parent, visits = tree["parent"], tree["visits"]
    kids = np.flatnonzero((parent == node) & (visits > 0) & (np.arange(parent.shape[0]) != 0))
    q = tree["q"][kids] if "q" in tree else np.zeros(kids.shape[0])
    return [int(k) for k in kids[np.lexsort((kids, -q, -visits[kids]))]]


def chosen_child(tree: dict[str, np.ndarray], agent_action: int | None) -> int | None:
    """The root child whose goal is the one the agent acted on (None: no choice, or the
    search never created that child)."""
    if agent_action is None:
        return None
    for k in children_by_visits(tree, 0):
        if int(tree["action"][k]) == int(agent_action):
            return k
    return None


def child_label(tree: dict[str, np.ndarray], node: int, goals: int, chosen: int | None) -> str:
    """The Child dropdown's line for ``node``, marked when it is the agent's choice."""
    label = render.node_label(tree, node, goals)
    return f"{label} {CHOICE_MARK}" if node == chosen else label


def explored_line(raw_m2: float, explorable_m2: float) -> str:
    """The imagined explored area clipped to what the scene can hold; the model's raw
    estimate (sum of P(explored) over the whole map frame) is named when it is larger."""
    shown_m2 = min(raw_m2, explorable_m2)
    line = f"imagined explored: {shown_m2:.1f} m² of {explorable_m2:.1f} m² explorable"
    if raw_m2 > explorable_m2:
        line += f" (the model's raw estimate: {raw_m2:.1f} m²)"
    return line


def created_nodes(tree: dict[str, np.ndarray]) -> np.ndarray:
    """The root and every node the search created, most visited first."""
    parent, visits = tree["parent"], tree["visits"]
    alive = np.flatnonzero(((parent >= 0) & (visits > 0)) | (np.arange(parent.shape[0]) == 0))
    return alive[np.argsort(-visits[alive], kind="stable")]


def node_from_label(label: str) -> int:
    """``"#12 goal 3 (0,3) N=4 ..."`` -> 12 (labels come from `render.node_label`)."""
    head = str(label).split()[0]
    if not head.startswith("#") or not head[1:].isdigit():
        raise SessionError(f"not a tree node: {label!r}")
    return int(head[1:])


def imagined_explored_m2(pred: np.ndarray, frame: tuple[float, float, float]) -> float:
    """Expected explored area of a decoded map ``[2, M, M]`` (sum of P(explored) x cell area)."""
    cell = float(frame[2]) / pred.shape[-1]
    return float(np.clip(pred[1], 0.0, 1.0).sum()) * cell * cell


def draw_goal_cell(img: np.ndarray, cell: int, goals: int, color=GOAL_RGB) -> np.ndarray:
    """Outline goal cell ``cell`` (row-major, row 0 = lowest y) on a display image
    (top = high y)."""
    import cv2

    n = img.shape[0]
    row, col = divmod(int(cell), goals)
    x0, x1 = int(round(col * n / goals)), int(round((col + 1) * n / goals)) - 1
    y0, y1 = int(round(n - (row + 1) * n / goals)), int(round(n - row * n / goals)) - 1
    out = img.copy()
    cv2.rectangle(out, (x0, y0), (x1, y1), color, max(1, n // 120))
    return out


def node_map_image(
    decoded: dict, frame: tuple[float, float, float], goals: int, action: int, size: int = 200
) -> np.ndarray:
    """One node's imagined map (display orientation) with its pose and the goal cell led to it."""
    img = render.to_display(render.predicted_map_rgb(decoded["map"]), min_size=size)
    if action >= 0:
        img = draw_goal_cell(img, action, goals)
    return render.draw_pose(img, decoded["pose"], frame, color=IMAGINED_RGB)


def walk_image(
    tree: dict[str, np.ndarray],
    path: list[int],
    decoded: dict[int, dict],
    frame: tuple[float, float, float],
    goals: int,
) -> np.ndarray:
    """The last `STRIP` nodes of ``path`` side by side, each captioned with its depth and id."""
    images = []
    for node in path[-STRIP:]:
        a = int(tree["action"][node])
        img = node_map_image(decoded[node], frame, goals, a)
        name = "root" if node == 0 else f"d{len(branch(tree, node)) - 1} #{node} goal {a}"
        images.append(render.caption(img, name))
    return render.side_by_side(images)


def breadcrumb(tree: dict[str, np.ndarray], path: list[int], goals: int) -> str:
    """``root -> #3 (2,5) -> #9 (2,6)``: the branch as goal cells (row, col)."""
    parts = ["root"]
    for node in path[1:]:
        a = int(tree["action"][node])
        parts.append(f"#{node} ({a // goals},{a % goals})")
    return " → ".join(parts)


# -- the tab -----------------------------------------------------------------------------------


class TreePanel:
    """The Tree tab's widgets and the walk's state; build it inside the tab's context.

    Args:
      server: the ViserServer (widgets are created on ``server.gui``; shared by all clients).
      session: the session whose last tree is shown (read through `snapshot` and `decode`).
      layer: the app's `SceneLayer`; the selected node's map and pose go to its "imagined"
        overlay and frustum.
      guard: wraps a callback so that failures become notifications (`LabApp._guard`).
      lock: the app's push lock (callbacks and pushes run on different threads).
    """

    def __init__(self, server: Any, session: Session, layer: Any,
                 guard: Callable[[str, Callable], Callable], lock: threading.RLock):
        gui = server.gui
        self.server = server
        self.session = session
        self.layer = layer
        self._lock = lock
        self._syncing = False
        self._tree: dict[str, np.ndarray] | None = None
        self._key: Any = None
        self._snap: dict | None = None
        self._decoded: dict[int, dict] = {}
        self.path: list[int] = []
        snap = session.snapshot()
        self._goals = int(snap["goals"])
        self._fig = render.tree_figure(None, self._goals)
        self.plot = gui.add_plotly(self._fig, aspect=1.3)
        self.note_md = gui.add_markdown(
            "Walk a branch: pick a child (most visited first), go up, or follow the best child. "
            "Pause the run first: every decision makes a new tree.  \n" + BEST_CHILD_NOTE
        )
        self.child_dd = gui.add_dropdown("Child", [NO_NODE])
        self.up_btn = gui.add_button("Up", disabled=True, hint="to the parent node")
        self.best_btn = gui.add_button("Best child", disabled=True,
                                       hint="down to the most visited child (ties: higher Q)")
        self.root_btn = gui.add_button("Root", disabled=True, hint="back to the root")
        self.node_dd = gui.add_dropdown("Jump to node", [NO_NODE])
        self.node_md = gui.add_markdown("")
        self.imagined_img = gui.add_image(
            np.full((8, 8, 3), 255, np.uint8), label="imagined map along the branch", format="png"
        )
        self.child_dd.on_update(guard("Tree child", self._on_child))
        self.node_dd.on_update(guard("Tree node", self._on_jump))
        self.up_btn.on_click(guard("Tree up", lambda e: self.up()))
        self.best_btn.on_click(guard("Tree best child", lambda e: self.best_child()))
        self.root_btn.on_click(guard("Tree root", lambda e: self.select(0)))

    # -- the walk --------------------------------------------------------------------------
    @property
    def selected(self) -> int | None:
        """The node the walk is at (None before the first tree)."""
        return self.path[-1] if self.path else None

    def children(self) -> list[int]:
        """The selected node's children, most visited first."""
        if self._tree is None or not self.path:
            return []
        return children_by_visits(self._tree, self.path[-1])

    def chosen(self) -> int | None:
        """The root child the agent acted on in the shown decision (None before a tree)."""
        if self._tree is None or self._snap is None:
            return None
        return chosen_child(self._tree, self._snap.get("agent_action"))

    def select(self, node: int) -> dict:
        """Walk to ``node`` of the current tree: decode it, show its branch. -> its decoding."""
        with self._lock:
            tree = self._current_tree()
            n = tree["parent"].shape[0]
            if isinstance(node, bool) or not isinstance(node, (int, np.integer)) \
                    or not 0 <= int(node) < n:
                raise SessionError(f"node must be an integer in [0, {n}), got {node!r}")
            node = int(node)
            if node != 0 and (tree["parent"][node] < 0 or tree["visits"][node] <= 0):
                raise SessionError(f"node {node} was never created by the search")
            path = branch(tree, node)
            for k in path[-STRIP:]:
                if k not in self._decoded:
                    self._decoded[k] = self.session.decode(k)
            self.path = path
            self._show()
            return self._decoded[node]

    def up(self) -> dict:
        """Walk to the parent of the selected node (SessionError at the root)."""
        if len(self.path) < 2:
            raise SessionError("already at the root")
        return self.select(self.path[-2])

    def down(self, rank: int = 0) -> dict:
        """Walk to the selected node's ``rank``-th most visited child."""
        kids = self.children()
        if not kids:
            raise SessionError(f"node {self.selected} has no children")
        if not 0 <= rank < len(kids):
            raise SessionError(f"node {self.selected} has {len(kids)} children, not {rank + 1}")
        return self.select(kids[rank])

    def best_child(self) -> dict:
        return self.down(0)

    def _current_tree(self) -> dict[str, np.ndarray]:
        if self._tree is None:
            raise SessionError("no search tree yet: take a step with an agent that searches")
        return self._tree

    # -- callbacks -------------------------------------------------------------------------
    def _on_child(self, event: Any) -> None:
        value = self.child_dd.value
        if self._syncing or value in (NO_NODE, NO_CHILD, LEAF):
            return
        self.select(node_from_label(value))

    def _on_jump(self, event: Any) -> None:
        value = self.node_dd.value
        if self._syncing or value == NO_NODE:
            return
        self.select(node_from_label(value))

    # -- pushing ---------------------------------------------------------------------------
    def sync(self, snap: dict) -> None:
        """Follow the session: a new tree restarts the walk at its root (cheap: no decoding)."""
        tree = snap["tree"]
        key = (snap["version"], snap["decisions"]) if tree is not None else None
        with self._lock:
            self._snap = snap
            if key == self._key:
                return
            self._key, self._tree, self._decoded = key, tree, {}
            self.path = [] if tree is None else [0]
            self._syncing = True
            try:
                labels = [NO_NODE] if tree is None else [NO_NODE] + [
                    render.node_label(tree, int(i), self._goals)
                    for i in created_nodes(tree)[:TREE_OPTIONS]
                ]
                self.node_dd.options = labels
                self.node_dd.value = NO_NODE
            finally:
                self._syncing = False
            self.layer.imagined.visible = False
            self._show_controls()
            if tree is None:
                self.node_md.content = ""
                self.imagined_img.image = np.full((8, 8, 3), 255, np.uint8)
            else:
                self.node_md.content = (
                    f"**{render.node_label(tree, 0, self._goals)}** · depth "
                    f"{int(tree['depth'].max())} · choose a child to see what it imagines"
                    + self._choice_note()
                )

    def _choice_note(self) -> str:
        tree, chosen = self._tree, self.chosen()
        if tree is None or chosen is None:
            return ""
        kids = children_by_visits(tree, 0)
        same = "the best child" if kids and kids[0] == chosen else f"best child: #{kids[0]}"
        return f"  \nthe agent chose #{chosen} (goal {int(tree['action'][chosen])}; {same})"

    def push_figure(self, snap: dict) -> None:
        """Redraw the tree figure (throttled with the app's images), marking the branch."""
        key = (snap["version"], snap["decisions"]) if snap["tree"] is not None else None
        with self._lock:
            mine = key == self._key  # a newer snapshot than the walk's: no branch to mark yet
            render.tree_figure(snap["tree"], self._goals, fig=self._fig,
                               selected=self.selected if mine else None,
                               branch=self.path if mine else ())
            self.plot.figure = self._fig

    def _show_controls(self) -> None:
        tree = self._tree
        kids = self.children()
        self._syncing = True
        try:
            if tree is None:
                options = [NO_NODE]
            elif kids:
                chosen = self.chosen() if self.selected == 0 else None
                options = [NO_CHILD] + [child_label(tree, k, self._goals, chosen) for k in kids]
            else:
                options = [LEAF]
            self.child_dd.options = options
            self.child_dd.value = options[0]
            if tree is not None and self.selected is not None:
                label = render.node_label(tree, self.selected, self._goals)
                if label in self.node_dd.options:
                    self.node_dd.value = label
        finally:
            self._syncing = False
        self.up_btn.disabled = len(self.path) < 2
        self.root_btn.disabled = len(self.path) < 2
        self.best_btn.disabled = not kids

    def _show(self) -> None:
        """Push the selected node: controls, text, branch image, 3D imagined pose and map."""
        tree, snap, node = self._tree, self._snap, self.selected
        frame, goals = tuple(snap["map_frame"]), self._goals
        out = self._decoded[node]
        area = imagined_explored_m2(out["map"], frame)
        explorable = float(snap["explorable_m2"])
        mark = f" {CHOICE_MARK}" if node == self.chosen() else ""
        lines = [f"**{render.node_label(tree, node, goals)}**{mark} · depth {len(self.path) - 1}",
                 breadcrumb(tree, self.path, goals)]
        x, y, h = (float(v) for v in out["pose"])
        pose_line = f"imagined pose: x={x:.2f} m, y={y:.2f} m, heading={np.degrees(h):.0f}°"
        area_line = explored_line(area, explorable)
        if len(self.path) > 1 and self.path[-2] in self._decoded:
            prev = self._decoded[self.path[-2]]
            gain = min(area, explorable) - min(imagined_explored_m2(prev["map"], frame), explorable)
            area_line += f"; {gain:+.1f} m² vs parent"
            moved = float(np.hypot(*(np.asarray(out["pose"][:2]) - prev["pose"][:2])))
            pose_line += f", {moved:.2f} m from the parent's"
        lines += [pose_line, area_line]
        with self.server.atomic():
            self._show_controls()
            self.node_md.content = "  \n".join(lines)
            self.imagined_img.image = walk_image(tree, self.path, self._decoded, frame, goals)
            big = render.draw_pose(render.to_display(render.predicted_map_rgb(out["map"])),
                                   out["pose"], frame, color=IMAGINED_RGB)
            self.layer.show_imagined(big, out["pose"])
            render.tree_figure(tree, goals, selected=node, fig=self._fig, branch=self.path)
            self.plot.figure = self._fig
