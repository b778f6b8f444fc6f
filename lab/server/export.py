"""Export a recording as one self-contained HTML page (viser's client + the episode embedded).

The episode is re-drawn with the lab's own `SceneLayer` on a private, loopback-only
ViserServer while viser's scene serializer (`ViserServer.get_scene_serializer()`) records the
scene messages with their timing: the robot drives its recorded path at `STEP_SECONDS` per
low-level step and the floor overlay shows the explored map after each decision. The bytes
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
from lab.server.scene3d import SceneLayer, _camera_wxyz
from lab.session import SessionError
from lab.session.recording import KIND_TELEOP, Recording

STEP_SECONDS = 0.06  # per low-level step: a 25-step decision takes 1.5 s
DECISION_PAUSE = 0.3  # extra seconds after each decision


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
        _update_overlay(layer, first)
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
            _update_overlay(layer, view)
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


def _update_overlay(layer: SceneLayer, view: dict) -> None:
    frame, m = view["map_frame"], view["obs_map"].shape[-1]

    def rs(g):
        return render.resample_to_frame(g, view["scene_origin"], view["resolution"], frame, m)

    truth = render.truth_map_rgb(
        rs(view["gt_obstacle"]), rs(view["gt_explorable"]), rs(view["map_explored"])
    )
    layer.overlays["ground truth"].image = render.to_display(truth)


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
