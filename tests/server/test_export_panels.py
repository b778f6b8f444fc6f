"""The exported file shows the maps and the coverage curve beside the room, after every
decision, and looks at the room the way the page does.

The export's scene recording is decoded as viser's player reads it (zstd, then msgpack).
"""

from __future__ import annotations

import numpy as np
import pytest

from lab.server import render
from lab.server.scene3d import floor_texture, overview_camera


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    import os

    from lab.baselines import FrontierAgent
    from lab.session import Session
    from lab.session.recording import Recording

    tmp = tmp_path_factory.mktemp("export_panels")
    old = os.environ.get("LAB_HOME")
    os.environ["LAB_HOME"] = str(tmp / "lab_home")
    try:
        with Session("cosy-flat", agent=FrontierAgent(10), seed=0,
                     env_kwargs={"max_steps": 80}) as s:  # fmt: skip
            s.set_recording(True)
            while not s.summary()["done"]:
                s.step()
            path = s.save_recording(tmp / "cosy.npz")
        yield Recording(path)
    finally:
        if old is None:
            os.environ.pop("LAB_HOME", None)
        else:
            os.environ["LAB_HOME"] = old


def _messages(data: bytes) -> list[tuple[float, dict]]:
    """The (time, message) pairs of viser scene-recording bytes."""
    import msgspec
    import zstandard

    size = int.from_bytes(data[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
    n = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + n])["messages"]


@pytest.fixture(scope="module")
def messages(recording):
    from lab.server.export import record_scene

    return _messages(record_scene(recording))


def test_maps_and_curve_are_in_the_file_and_follow_every_decision(recording, messages):
    made = {(m["type"], m.get("name")) for _, m in messages}
    assert ("ImageMessage", "/export/maps/truth") in made
    assert ("ImageMessage", "/export/maps/sensor") in made
    assert ("LineSegmentsMessage", "/export/coverage/curve") in made
    updates: dict[str, list[tuple[float, dict]]] = {}
    for t, m in messages:
        if m["type"] == "SceneNodeUpdateMessage":
            updates.setdefault(m["name"], []).append((t, m["updates"]))
    for name in ("/export/maps/truth", "/export/maps/sensor"):
        images = [t for t, u in updates[name] if "_data" in u]
        assert len(images) >= recording.frames - 1, name  # a new map after each decision
        assert max(images) > 0.5 * max(t for t, _ in messages)  # ... all along the timeline
    assert len(updates["/export/coverage/curve"]) >= 2  # the curve grows
    last = recording.view(recording.frames - 1)
    title = [u["text"] for _, u in updates["/export/coverage/title"] if "text" in u][-1]
    assert title == (f"coverage {100 * last['coverage_ratio']:.1f} % at step "
                     f"{last['steps']}/{last['max_steps']}")  # fmt: skip


def test_panels_lie_beside_the_room_and_show_its_maps(recording):
    import viser

    from lab.server.export import ExportPanels

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = recording.view(recording.frames - 1)
        x0, y0, side = view["map_frame"]
        panels = ExportPanels(server, view["map_frame"])
        truth, sensor, _ = render.map_images(view)
        panels.update(view, truth, sensor)
        np.testing.assert_array_equal(panels.maps["truth"].image, floor_texture(truth))
        np.testing.assert_array_equal(panels.maps["sensor"].image, floor_texture(sensor))
        for handle in panels.maps.values():  # right of the room, not over it
            assert handle.position[0] - handle.render_width / 2 > x0 + side
        bx, by, bw, bh = panels.box
        assert bx + bw < x0  # the curve: left of the room
        pts = panels.curve_points(view)
        np.testing.assert_allclose(pts[0], (bx, by))
        ratio = view["curve"][-1] / view["explorable_m2"]
        steps = view["curve_every"] * len(view["curve"])
        np.testing.assert_allclose(pts[-1], (bx + steps / view["max_steps"] * bw, by + ratio * bh))
        assert np.all(np.diff(pts[:, 0]) > 0)
    finally:
        server.stop()


def test_the_file_looks_at_the_room_as_the_page_does(recording, messages):
    """One camera convention: the same direction (from the south, down at the room's centre)
    and the same up, in the live page and in the export."""
    view = recording.view(0)
    page_at, page_look, page_up = overview_camera(view["map_frame"])
    cam = {m["type"]: m for _, m in messages if m["type"].startswith("SetCamera")}
    file_at = np.array(cam["SetCameraPositionMessage"]["position"])
    file_look = np.array(cam["SetCameraLookAtMessage"]["look_at"])
    assert tuple(cam["SetCameraUpDirectionMessage"]["position"]) == page_up == (0.0, 0.0, 1.0)

    def unit(v):
        v = np.asarray(v, np.float64)
        return v / np.linalg.norm(v)

    np.testing.assert_allclose(unit(file_look - file_at),
                               unit(np.subtract(page_look, page_at)), atol=1e-9)  # fmt: skip
    x0, y0, side = view["map_frame"]
    np.testing.assert_allclose(file_look[:2], (x0 + side / 2, y0 + side / 2))
    assert page_at[1] < page_look[1] and page_at[2] > 0  # south of it, above it
