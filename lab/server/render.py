"""Pure converters from snapshot arrays to images and figures (no viser, no session).

Map images are drawn in the square map frame ``(x0, y0, side)``; image row 0 is the top,
i.e. the *highest* y (the scene grid's row 0 is the lowest y, so grids are flipped). The 3D
floor needs the other order: `lab.server.scene3d.floor_texture` turns these images over.

Every colour the page draws with is named here once, so the 2-D panels, the 3D scene, the
race chart and the Help page's colour key (`OVERLAY_KEY`, `HEATMAP_KEY`) cannot disagree.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

UNKNOWN_RGB = (96, 99, 110)
FREE_RGB = (238, 236, 226)
OBSTACLE_RGB = (33, 37, 48)
EXPLORABLE_RGB = (200, 214, 190)
VISITED_RGB = (66, 140, 244)
ROBOT_RGB = (230, 60, 50)
PREDICTED_POSE_RGB = (31, 111, 235)
PATH_RGB = (250, 160, 20)  # the planned path and its goal
CHOICE_RGB = (150, 60, 220)  # the agent's own choice beside a hand-picked goal
GRID_RGB = (120, 120, 130)
HEAT_LOW_RGB = (255, 200, 80)  # a goal cell the search visited least (but visited)
HEAT_HIGH_RGB = (255, 40, 0)  # the most visited goal cell
UNREACHABLE_RGBA = (90, 90, 90, 70)
# The two lanes of a race, A then B: controls, chart, 3D robots and paths, and maps.
LANE_RGB = ((230, 60, 50), (40, 110, 230))
LANE_NAMES = ("red", "blue")

OVERLAY_KEY = (
    (UNKNOWN_RGB, "unknown: not seen yet (sensor, predicted) or outside the room (truth)"),
    (EXPLORABLE_RGB, "ground truth: explorable floor not yet seen"),
    (FREE_RGB, "free floor already seen"),
    (OBSTACLE_RGB, "obstacle (wall or furniture)"),
    (VISITED_RGB, "sensor map: cells the robot has driven over"),
    (ROBOT_RGB, "the robot (dot + heading tick)"),
    (PREDICTED_POSE_RGB, "predicted map: the pose the SLAM head believes"),
)
SCENE_KEY = (
    (ROBOT_RGB, "the robot, its camera frustum and the ball above the walls"),
    (VISITED_RGB, "where the robot has been"),
    (PATH_RGB, "the planned path and the current goal"),
    (CHOICE_RGB, "the agent's own choice, when you picked the goal"),
    (PREDICTED_POSE_RGB, "Tree tab: the pose a node imagines"),
)
HEATMAP_KEY = (
    (HEAT_LOW_RGB, "a goal cell the search visited a little"),
    (HEAT_HIGH_RGB, "the most visited goal cell (usually the one chosen)"),
    (UNREACHABLE_RGBA[:3], "grey: the planner cannot reach this cell"),
)


def hex_color(rgb: tuple[int, ...]) -> str:
    """``(r, g, b)`` -> ``"#rrggbb"`` (what plotly and the Help page's colour chips read)."""
    return "#" + "".join(f"{int(v):02x}" for v in rgb[:3])


def resample_to_frame(
    grid: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    frame: tuple[float, float, float],
    size: int,
) -> np.ndarray:
    """Nearest-neighbour resample of a scene grid ``[H, W]`` into the map frame ``[size, size]``.

    Row i of the output covers y in [y0 + i*side/size, ...) (lowest y first, like the scene
    grid); cells outside the scene are 0.
    """
    x0, y0, side = frame
    centers = (np.arange(size) + 0.5) * side / size
    rows = np.floor((y0 + centers - origin[1]) / resolution).astype(np.int64)
    cols = np.floor((x0 + centers - origin[0]) / resolution).astype(np.int64)
    h, w = grid.shape
    rok = (rows >= 0) & (rows < h)
    cok = (cols >= 0) & (cols < w)
    out = np.zeros((size, size), grid.dtype)
    sub = grid[np.clip(rows, 0, h - 1)][:, np.clip(cols, 0, w - 1)]
    mask = rok[:, None] & cok[None, :]
    out[mask] = sub[mask]
    return out


def sensor_map_rgb(
    obstacle: np.ndarray, explored: np.ndarray, visited: np.ndarray | None = None
) -> np.ndarray:
    """The robot's own map: unknown / free / obstacle (+ visited cells).
    ``[H, W] -> [H, W, 3] uint8``."""
    img = np.empty(obstacle.shape + (3,), np.uint8)
    img[:] = UNKNOWN_RGB
    img[explored.astype(bool)] = FREE_RGB
    if visited is not None:
        img[visited.astype(bool)] = VISITED_RGB
    img[obstacle.astype(bool)] = OBSTACLE_RGB
    return img


def truth_map_rgb(
    obstacle: np.ndarray, explorable: np.ndarray, explored: np.ndarray | None = None
) -> np.ndarray:
    """Ground truth: explorable floor, obstacles, and (if given) the explored part brighter."""
    img = np.empty(obstacle.shape + (3,), np.uint8)
    img[:] = UNKNOWN_RGB
    explorable = explorable.astype(bool)
    img[explorable] = EXPLORABLE_RGB
    if explored is not None:
        img[explorable & explored.astype(bool)] = FREE_RGB
    img[obstacle.astype(bool)] = OBSTACLE_RGB
    return img


def predicted_map_rgb(pred: np.ndarray) -> np.ndarray:
    """The SLAM head's belief ``[2, M, M]`` (obstacle, explored probabilities) -> ``[M, M, 3]``."""
    p_obs = np.clip(pred[0], 0.0, 1.0)[..., None]
    p_exp = np.clip(pred[1], 0.0, 1.0)[..., None]
    unknown = np.array(UNKNOWN_RGB, np.float32)
    free = np.array(FREE_RGB, np.float32)
    wall = np.array(OBSTACLE_RGB, np.float32)
    img = unknown + p_exp * (free - unknown)
    img = img + p_obs * (wall - img)
    return img.astype(np.uint8)


def to_display(img: np.ndarray, min_size: int = 240) -> np.ndarray:
    """Flip a lowest-y-first image to top-is-up and upscale it (nearest) for crisp cells."""
    img = np.ascontiguousarray(img[::-1])
    k = max(1, int(np.ceil(min_size / max(img.shape[0], 1))))
    if k > 1:
        img = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
    return img


def frame_to_pixel(
    frame: tuple[float, float, float], n: int, x: float, y: float
) -> tuple[float, float]:
    """Metric ``(x, y)`` -> ``(column, row)`` in pixels of an ``n x n`` display image of the
    map frame (row 0 = highest y); pixel ``(r, c)`` spans ``[c, c + 1) x [r, r + 1)``."""
    x0, y0, side = frame
    return (x - x0) / side * n, n - (y - y0) / side * n


def draw_pose(
    img: np.ndarray, pose: np.ndarray, frame: tuple[float, float, float], color=ROBOT_RGB
) -> np.ndarray:
    """Draw a robot marker (dot + heading tick) on a display image of the map frame."""
    n = img.shape[0]
    px, py = frame_to_pixel(frame, n, pose[0], pose[1])
    r = max(3, n // 60)
    out = img.copy()
    center = (int(round(px)), int(round(py)))
    tip = (int(round(px + 2.5 * r * np.cos(pose[2]))), int(round(py - 2.5 * r * np.sin(pose[2]))))
    cv2.line(out, center, tip, color, max(1, r // 2), cv2.LINE_AA)
    cv2.circle(out, center, r, color, -1, cv2.LINE_AA)
    return out


def map_images(
    view: dict, poses: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A snapshot (or recorded view) -> its ground-truth, sensor and predicted maps as
    top-is-up display images of the map frame, with (``poses``) each robot marker drawn where
    that map puts it; the predicted map is None for an agent without a SLAM head.
    ``[N, N, 3]`` each."""
    if not poses:
        view = dict(view, pose=None, sensor_pose=None, predicted_pose=None)
    frame, m = view["map_frame"], view["obs_map"].shape[-1]

    def rs(grid: np.ndarray) -> np.ndarray:
        return resample_to_frame(grid, view["scene_origin"], view["resolution"], frame, m)

    truth = truth_map_rgb(
        rs(view["gt_obstacle"]), rs(view["gt_explorable"]), rs(view["map_explored"])
    )
    obs = view["obs_map"]

    def marked(img: np.ndarray, pose: np.ndarray | None, color=ROBOT_RGB) -> np.ndarray:
        img = to_display(img)
        return img if pose is None else draw_pose(img, pose, frame, color=color)

    truth = marked(truth, view["pose"])
    sensor = marked(sensor_map_rgb(obs[0], obs[1], obs[2]), view["sensor_pose"])
    if view.get("predicted_map") is None:
        return truth, sensor, None
    pose = view.get("predicted_pose")
    pose = view["sensor_pose"] if pose is None else pose
    return truth, sensor, marked(predicted_map_rgb(view["predicted_map"]), pose,
                                 PREDICTED_POSE_RGB)  # fmt: skip


def caption(img: np.ndarray, text: str, swatch: tuple[int, int, int] | None = None) -> np.ndarray:
    """A caption band above an image; with ``swatch``, a square of that colour before the text
    (a race lane's colour)."""
    band = np.full((22, img.shape[1], 3), 250, np.uint8)
    x = 6
    if swatch is not None:
        band[4:18, 4:18] = swatch
        x = 24
    cv2.putText(band, text, (x, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    return np.concatenate([band, img], axis=0)


def placeholder(shape: tuple[int, int], text: str) -> np.ndarray:
    """A grey image with a centred note, for a map the agent does not have."""
    img = np.full(shape + (3,), 235, np.uint8)
    size = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)[0]
    org = (max(2, (shape[1] - size[0]) // 2), shape[0] // 2)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.4, (90, 90, 90), 1, cv2.LINE_AA)
    return img


def side_by_side(images: list[np.ndarray], gap: int = 6) -> np.ndarray:
    h = max(i.shape[0] for i in images)
    parts = []
    for k, im in enumerate(images):
        if im.shape[0] < h:
            im = np.concatenate([im, np.full((h - im.shape[0],) + im.shape[1:], 255, np.uint8)])
        parts.append(im)
        if k < len(images) - 1:
            parts.append(np.full((h, gap, 3), 255, np.uint8))
    return np.concatenate(parts, axis=1)


def depth_rgb(depth: np.ndarray, max_m: float = 10.0) -> np.ndarray:
    """Depth in metres ``[S, S]`` -> a colour map (near = bright) ``[S, S, 3] uint8``."""
    d = np.clip(np.nan_to_num(depth, nan=max_m) / max_m, 0.0, 1.0)
    gray = ((1.0 - d) * 255).astype(np.uint8)
    return cv2.applyColorMap(gray, cv2.COLORMAP_VIRIDIS)[..., ::-1].copy()


def camera_panel(rgb: np.ndarray, depth: np.ndarray, size: int = 256) -> np.ndarray:
    """The first-person RGB frame and its depth side by side, each ``size`` pixels square."""
    frames = [
        cv2.resize(img, (size, size), interpolation=cv2.INTER_NEAREST)
        for img in (rgb, depth_rgb(depth))
    ]
    return side_by_side(frames)


def heatmap_rgba(
    weights: np.ndarray | None, goals: int, valid: np.ndarray | None = None, cell_px: int = 16
) -> np.ndarray:
    """Root visit distribution ``[G*G]`` -> a translucent floor texture ``[G*k, G*k, 4]``
    (top = high y).

    Unreachable goal cells are grey; cells the search never visited stay clear.
    """
    g = goals
    w = np.zeros(g * g) if weights is None else np.asarray(weights, np.float64).reshape(g * g)
    peak = w.max() if w.size and w.max() > 0 else 1.0
    t = (w / peak).reshape(g, g)
    rgba = np.zeros((g, g, 4), np.float64)
    # orange -> red, alpha grows with the weight
    low, high = np.array(HEAT_LOW_RGB, np.float64), np.array(HEAT_HIGH_RGB, np.float64)
    rgba[..., :3] = low * (1 - t[..., None]) + high * t[..., None]
    rgba[..., 3] = np.where(t > 0, 60 + 150 * t, 0)
    if valid is not None:
        bad = ~np.asarray(valid, bool).reshape(g, g)
        rgba[bad] = UNREACHABLE_RGBA
    img = rgba.astype(np.uint8)[::-1]
    return np.repeat(np.repeat(img, cell_px, axis=0), cell_px, axis=1)


def grid_segments(frame: tuple[float, float, float], goals: int, z: float) -> np.ndarray:
    """Line segments ``[2*(G+1), 2, 3]`` of the goal grid over the map frame."""
    x0, y0, side = frame
    ticks = np.linspace(0.0, side, goals + 1)
    segs = []
    for t in ticks:
        segs.append([[x0 + t, y0, z], [x0 + t, y0 + side, z]])
        segs.append([[x0, y0 + t, z], [x0 + side, y0 + t, z]])
    return np.asarray(segs, np.float32)


def polyline_segments(points: np.ndarray, z: float) -> np.ndarray:
    """Points ``[n, >=2]`` -> consecutive segments ``[max(n-1, 1), 2, 3]`` at height z
    (degenerate if n < 2)."""
    pts = np.asarray(points, np.float32)
    if pts.shape[0] == 0:
        pts = np.zeros((1, 2), np.float32)
    xyz = np.concatenate([pts[:, :2], np.full((pts.shape[0], 1), z, np.float32)], axis=1)
    if xyz.shape[0] == 1:
        xyz = np.concatenate([xyz, xyz])
    return np.stack([xyz[:-1], xyz[1:]], axis=1)


# -- the search tree ---------------------------------------------------------------------------


def tree_layout(tree: dict[str, np.ndarray], max_nodes: int = 120) -> dict[str, np.ndarray]:
    """A tidy top-down layout of the expanded nodes with the most visits.

    Returns ``nodes [K]`` (node ids), ``x [K]``, ``y [K]`` (= -depth) and ``edges [E, 2]``
    (indices into ``nodes``). Leaves are spread evenly; a parent sits above its children.
    """
    parent = np.asarray(tree["parent"])
    n = parent.shape[0]
    visits = np.asarray(tree.get("visits", np.ones(n)))
    alive = (parent >= 0) | (np.arange(n) == 0)
    alive &= (visits > 0) | (np.arange(n) == 0)
    ids = np.flatnonzero(alive)
    if ids.size > max_nodes:
        # keep the most visited, then their ancestors, so the drawing stays a tree
        top = set(ids[np.argsort(-visits[ids], kind="stable")[:max_nodes]].tolist()) | {0}
        for i in list(top):
            j = i
            while j > 0 and parent[j] >= 0:
                j = int(parent[j])
                top.add(j)
        ids = np.array(sorted(top))
    keep = set(ids.tolist())
    children: dict[int, list[int]] = {int(i): [] for i in ids}
    for i in ids:
        p = int(parent[i])
        if i != 0 and p in keep:
            children[p].append(int(i))
    for c in children.values():
        c.sort(key=lambda k: -visits[k])
    x: dict[int, float] = {}
    depth: dict[int, int] = {}
    cursor = [0.0]

    def place(i: int, d: int) -> None:
        depth[i] = d
        if not children[i]:
            x[i] = cursor[0]
            cursor[0] += 1.0
            return
        for c in children[i]:
            place(c, d + 1)
        x[i] = 0.5 * (x[children[i][0]] + x[children[i][-1]])

    import sys

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 4 * len(ids) + 100))
    place(0, 0)
    nodes = np.array([i for i in ids if i in x], np.int64)
    index = {int(i): k for k, i in enumerate(nodes)}
    edges = np.array(
        [
            [index[int(parent[i])], index[int(i)]]
            for i in nodes
            if i != 0 and int(parent[i]) in index
        ],
        np.int64,
    ).reshape(-1, 2)
    return {
        "nodes": nodes,
        "x": np.array([x[int(i)] for i in nodes]),
        "y": -np.array([depth[int(i)] for i in nodes], np.float64),
        "edges": edges,
    }


def node_label(tree: dict[str, np.ndarray], i: int, goals: int) -> str:
    """One line for a node: id, goal cell (row, col), visits, Q, prior, reward."""
    a = int(tree["action"][i]) if "action" in tree else -1
    cell = "root" if i == 0 or a < 0 else f"goal {a} ({a // goals},{a % goals})"
    parts = [f"#{i}", cell, f"N={int(tree['visits'][i])}" if "visits" in tree else ""]
    if "q" in tree:
        parts.append(f"Q={float(tree['q'][i]):.3f}")
    if "prior" in tree and i != 0:
        parts.append(f"P={float(tree['prior'][i]):.3f}")
    if "reward" in tree and i != 0:
        parts.append(f"r={float(tree['reward'][i]):.3f}")
    return " ".join(p for p in parts if p)


def tree_figure(
    tree: dict[str, np.ndarray] | None,
    goals: int,
    selected: int | None = None,
    fig: Any = None,
    branch: Any = (),
) -> Any:
    """A plotly figure of the search tree: marker size ~ visits, colour = Q.

    ``selected`` and the nodes of ``branch`` (e.g. the root-to-selected path) are ringed.
    With ``fig`` (a figure this function made before) its traces are updated in place, which
    is several times cheaper than building a new figure.
    """
    import plotly.graph_objects as go

    if fig is None:
        fig = go.Figure(
            data=[
                go.Scatter(
                    x=[], y=[], mode="lines", line=dict(color="#b0b4bc", width=1), hoverinfo="skip"
                ),
                go.Scatter(
                    x=[],
                    y=[],
                    mode="markers",
                    marker=dict(colorscale="RdYlGn", line=dict(width=1, color="#333")),
                    hoverinfo="text",
                ),
                go.Scatter(
                    x=[],
                    y=[],
                    mode="markers",
                    marker=dict(color="rgba(0,0,0,0)", line=dict(width=3, color="#1f6feb")),
                    hoverinfo="skip",
                ),
            ]
        )
        fig.update_layout(
            margin=dict(l=4, r=4, t=24, b=4),
            height=300,
            showlegend=False,
            xaxis=dict(visible=False),
            yaxis=dict(visible=False),
            plot_bgcolor="white",
            title=dict(text="search tree (size = visits, colour = Q)", font=dict(size=12)),
        )
    edges_t, nodes_t, sel_t = fig.data
    with fig.batch_update():
        fig.layout.annotations = []
        if tree is None:
            edges_t.x, edges_t.y, nodes_t.x, nodes_t.y, sel_t.x, sel_t.y = [], [], [], [], [], []
            fig.add_annotation(text="no search tree (this agent does not search)", showarrow=False)
            return fig
        lay = tree_layout(tree)
        nodes, x, y, edges = lay["nodes"], lay["x"], lay["y"], lay["edges"]
        ex: list = []
        ey: list = []
        for a, b in edges:
            ex += [float(x[a]), float(x[b]), None]
            ey += [float(y[a]), float(y[b]), None]
        visits = (
            tree["visits"][nodes].astype(np.float64) if "visits" in tree else np.ones(nodes.size)
        )
        q = tree["q"][nodes] if "q" in tree else tree.get("value", np.zeros_like(visits))[nodes]
        size = 6 + 22 * np.sqrt(visits / max(visits.max(), 1.0))
        edges_t.x, edges_t.y = ex, ey
        nodes_t.x, nodes_t.y = x.tolist(), y.tolist()
        nodes_t.marker.size = size.tolist()
        nodes_t.marker.color = np.asarray(q, np.float64).tolist()
        nodes_t.text = [node_label(tree, int(i), goals) for i in nodes]
        ringed = [int(i) for i in branch] + ([] if selected is None else [int(selected)])
        shown = {int(i): k for k, i in enumerate(nodes.tolist())}
        ks = list(dict.fromkeys(shown[i] for i in ringed if i in shown))
        sel_t.x, sel_t.y = [float(x[k]) for k in ks], [float(y[k]) for k in ks]
        sel_t.marker.size = [float(size[k] + 8) for k in ks]
    return fig


def curve_figure(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    title: str,
    y_title: str,
    height: int = 220,
    fig: Any = None,
    colors: dict[str, tuple[int, int, int]] | None = None,
) -> Any:
    """Line plot of named (x, y) series; with ``fig`` (made here before) updated in place.

    ``colors`` fixes a series' line colour (e.g. a race lane's); others get plotly's cycle.
    """
    import plotly.graph_objects as go

    if fig is None:
        fig = go.Figure()
        fig.update_layout(
            margin=dict(l=40, r=8, t=26, b=30),
            height=height,
            yaxis=dict(title=y_title),
            legend=dict(orientation="h", y=-0.25),
            plot_bgcolor="white",
        )
    with fig.batch_update():
        names = list(series)
        if [t.name for t in fig.data] != names:
            fig.data = []
            for name in names:
                fig.add_trace(go.Scatter(x=[], y=[], mode="lines", name=name))
        for trace, name in zip(fig.data, names):
            xs, ys = series[name]
            trace.x, trace.y = np.asarray(xs).tolist(), np.asarray(ys).tolist()
            if colors and name in colors:
                trace.line.color = hex_color(colors[name])
        fig.layout.title = dict(text=title, font=dict(size=12))
        fig.layout.showlegend = len(series) > 1
    return fig


def keep_legend_inside(fig: Any) -> Any:
    """The legend in the plot's top-right corner, where a narrow panel cannot push it out."""
    fig.update_layout(legend=dict(orientation="v", x=0.99, xanchor="right", y=0.99,
                                  yanchor="top", bgcolor="rgba(255,255,255,0.7)"))
    return fig


def ratio_axis(fig: Any) -> Any:
    """A ratio's y axis: 0 to 1 whatever the data (an empty plot too)."""
    fig.update_layout(yaxis=dict(range=[0.0, 1.02], title="ratio"))
    return fig
