"""Export a recording as one self-contained HTML page (viser's client + the episode embedded).

The episode is re-drawn with the lab's own `SceneLayer` on a private, loopback-only
ViserServer while viser's scene serializer (`ViserServer.get_scene_serializer()`) records the
scene messages with their timing: the robot drives its recorded path at `STEP_SECONDS` per
low-level step, and after each decision the floor overlay shows the explored map and
`ExportPanels` beside the room show the ground-truth and sensor maps (right) and the coverage
curve (left), as the page's 2-D panels do. The bytes
go into viser's built client as ``window.__VISER_EMBED_DATA__`` (base64), as viser's own
``as_html()`` does, so the file plays offline with viser's timeline. Optionally the same
recording is written as a ``.viser`` file next to a copy of the client, for hosting
(``client/index.html?playbackPath=../NAME.viser``).
"""

from __future__ import annotations

import base64
import contextlib
import io
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import viser

from lab.server import render
from lab.server.scene3d import (
    SceneLayer,
    _camera_wxyz,
    floor_placement,
    floor_texture,
    set_camera,
)
from lab.session import SessionError
from lab.session.recording import KIND_TELEOP, Recording

STEP_SECONDS = 0.06  # per low-level step: a 25-step decision takes 1.5 s
DECISION_PAUSE = 0.3  # extra seconds after each decision
GAP = 0.06  # between the room and a panel, as a share of the map frame's side
Z_PANEL = 0.01
EXPORT_DISTANCE = 0.62  # the file fills a whole window: stand closer than the page does


def client_build_dir() -> Path:
    """viser's built web client (one index.html) inside the installed package."""
    return Path(viser.__file__).parent / "client" / "build"


def record_scene(recording: Recording) -> bytes:
    """The episode as viser scene-recording bytes (what a ``.viser`` file holds)."""
    from lab.scenes import CAMERA_HEIGHT, load_scene, scene_mesh

    name = recording.meta["scene"]
    try:
        scene = load_scene(name)
    except Exception as e:
        raise SessionError(
            f"cannot export: the recording's scene {name!r} is not available ({e})"
        ) from None
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints its address banner
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        layer = SceneLayer(server, CAMERA_HEIGHT)
        first = recording.view(0)
        layer.set_scene(scene.name, scene_mesh(scene), first["map_frame"], first["goals"])
        layer.heatmap.visible = False
        layer.update_agent(first)
        panels = ExportPanels(server, first["map_frame"])
        set_camera(server, panels.extent, distance=EXPORT_DISTANCE)
        _update_overlay(layer, panels, first)
        serializer = server.get_scene_serializer()
        serializer.insert_sleep(DECISION_PAUSE)
        for i in range(1, recording.frames):
            view = recording.view(i)
            path = view["last_path"]
            if recording.data["kind"][i] == KIND_TELEOP or path.shape[0] < 2:
                poses = view["pose"][None]
            else:
                poses = path[1:]
            goal_view = dict(view, hand_picked=False)
            for pose in poses:  # the robot drives its recorded path
                _move(layer, pose)
                serializer.insert_sleep(STEP_SECONDS)
            layer.update_agent(goal_view)
            _update_overlay(layer, panels, view)
            serializer.insert_sleep(DECISION_PAUSE)
        return serializer.serialize()
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def _move(layer: SceneLayer, pose: np.ndarray) -> None:
    # Only the robot's nodes: re-sending the growing trajectory every step would bloat the file.
    x, y, h = (float(v) for v in pose)
    layer.robot.position = (x, y, 0.15)
    layer.pin.position = (x, y, layer.pin_height)
    layer.frustum.position = (x, y, layer.camera_height)
    layer.frustum.wxyz = _camera_wxyz(h)


def _update_overlay(layer: SceneLayer, panels: "ExportPanels", view: dict) -> None:
    truth, sensor, _ = render.map_images(view, poses=False)
    # the floor's robot drives on between decisions: no marker of where the decision ended
    layer.set_overlay_image("ground truth", truth)
    frame = view["map_frame"]
    panels.update(view, render.draw_pose(truth, view["pose"], frame),
                  render.draw_pose(sensor, view["sensor_pose"], frame))  # fmt: skip


class ExportPanels:
    """The page's 2-D panels as scene nodes beside the room (the file has no GUI): the
    ground-truth map (upper right), the sensor map (lower right) and the coverage curve
    (left), each half the map frame's side, lying on the floor, north up like the room.

    Args:
      server: the export's private ViserServer.
      frame: the map frame ``(x0, y0, side)`` of the room.
    """

    def __init__(self, server: viser.ViserServer, frame: tuple[float, float, float]):
        x0, y0, side = frame
        half, gap = side / 2, GAP * side
        sc = server.scene
        blank = np.full((8, 8, 3), 255, np.uint8)
        self.maps = {}
        for name, bottom in (("truth", y0 + half), ("sensor", y0)):
            at, size, _ = floor_placement((x0 + side + gap, bottom, half), Z_PANEL)
            self.maps[name] = sc.add_image(f"/export/maps/{name}", blank, render_width=size,
                                           render_height=size, format="png", position=at,
                                           cast_shadow=False, receive_shadow=False)  # fmt: skip
            sc.add_label(f"/export/maps/{name}_label",
                         "ground truth" if name == "truth" else "sensor map",
                         position=(at[0] - size / 2, at[1] + size / 2 + gap / 3, 0.05),
                         anchor="bottom-left")  # fmt: skip
        # the curve's axes: x = steps (0 .. max_steps), y = coverage ratio (0 .. 1)
        self.box = (x0 - gap - half, y0 + side / 2 - side / 6, half, side / 3)  # x, y, w, h
        bx, by, bw, bh = self.box
        ticks = [[[bx, by + f * bh, Z_PANEL], [bx + bw, by + f * bh, Z_PANEL]]
                 for f in (0.0, 0.25, 0.5, 0.75, 1.0)]  # fmt: skip
        ticks += [[[bx, by, Z_PANEL], [bx, by + bh, Z_PANEL]],
                  [[bx + bw, by, Z_PANEL], [bx + bw, by + bh, Z_PANEL]]]  # fmt: skip
        sc.add_line_segments("/export/coverage/axes", np.asarray(ticks, np.float32),
                             render.GRID_RGB, thickness=side / 400)  # fmt: skip
        sc.add_label("/export/coverage/top", "100 %", position=(bx - 0.05, by + bh, 0.05),
                     anchor="center-right")  # fmt: skip
        sc.add_label("/export/coverage/zero", "0", position=(bx - 0.05, by, 0.05),
                     anchor="center-right")  # fmt: skip
        self.title = sc.add_label("/export/coverage/title", "coverage",
                                  position=(bx, by + bh + 0.1 * bh, 0.05),
                                  anchor="bottom-left")  # fmt: skip
        self.curve = sc.add_line_segments("/export/coverage/curve", np.zeros((1, 2, 3), np.float32),
                                          render.VISITED_RGB, thickness=side / 60)  # fmt: skip
        width = side + 2 * (gap + half)  # curve, room and maps in one row, centred on the room
        self.extent = (bx, y0 + side / 2 - width / 2, width)

    def update(self, view: dict, truth: np.ndarray, sensor: np.ndarray) -> None:
        """Show one decision: its two maps (top-is-up display images) and the curve so far."""
        self.maps["truth"].image = floor_texture(truth)
        self.maps["sensor"].image = floor_texture(sensor)
        self.curve.points = render.polyline_segments(self.curve_points(view), Z_PANEL + 0.01)
        self.title.text = (f"coverage {100 * view['coverage_ratio']:.1f} % at step "
                           f"{view['steps']}/{view['max_steps']}")  # fmt: skip

    def curve_points(self, view: dict) -> np.ndarray:
        """The coverage curve so far in world ``(x, y)`` on the panel ``[n + 1, 2]``, from
        ``(step 0, 0 %)``."""
        bx, by, bw, bh = self.box
        ratio = np.asarray(view["curve"], np.float64) / max(view["explorable_m2"], 1e-9)
        steps = view["curve_every"] * np.arange(1, ratio.shape[0] + 1)
        xs = np.concatenate([[0.0], steps]) / max(view["max_steps"], 1)
        ys = np.concatenate([[0.0], np.clip(ratio, 0.0, 1.0)])
        return np.stack([bx + xs * bw, by + ys * bh], axis=1)


def embed_html(scene_bytes: bytes, title: str = "NTS Lab episode") -> str:
    """viser's client page with ``scene_bytes`` embedded (as viser's ``as_html`` builds it)."""
    client = (client_build_dir() / "index.html").read_text(encoding="utf-8")
    b64 = base64.b64encode(scene_bytes).decode("ascii")
    inject = (
        f'<script>window.__VISER_EMBED_DATA__="{b64}";'
        "window.__VISER_EMBED_CONFIG__={darkMode:false};</script>"
    )
    head_end = client.index("</head>")
    html = client[:head_end] + inject + client[head_end:]
    return html.replace("<title>Viser</title>", f"<title>{_escape(title)}</title>", 1)


def export_recording(
    recording_path: str | Path, out: str | Path, *, viser_dir: str | Path | None = None
) -> dict:
    """Write ``out`` (.html); with ``viser_dir``, also ``NAME.viser`` and ``client/`` there.

    Returns ``{"html": path, "bytes": size, "viser": path or None, "frames", "seconds"}``.
    SessionError (nothing written) for a bad recording or output path.
    """
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise SessionError(f"the export is an .html file, not {out.name!r}")
    if not out.parent.is_dir():
        raise SessionError(f"folder {str(out.parent)!r} does not exist")
    recording = Recording(recording_path)
    data = record_scene(recording)
    meta = recording.meta
    title = f"{meta['scene']} seed {meta['seed']}: {meta['agent']} (NTS Lab)"
    _write_atomic(out, embed_html(data, title).encode("utf-8"))
    viser_path = None
    if viser_dir is not None:
        folder = Path(viser_dir)
        folder.mkdir(parents=True, exist_ok=True)
        viser_path = folder / (out.stem + ".viser")
        _write_atomic(viser_path, data)
        shutil.copytree(client_build_dir(), folder / "client", dirs_exist_ok=True)
    steps = int(recording.data["steps"][-1])
    return {
        "html": str(out),
        "bytes": out.stat().st_size,
        "viser": None if viser_path is None else str(viser_path),
        "frames": recording.frames,
        "seconds": round(steps * STEP_SECONDS + recording.frames * DECISION_PAUSE, 1),
    }


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".export-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # a file to share: the usual mode, not mkstemp's 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
