"""The Help tab covers every tab, and its colour keys are the colours the page draws."""

from __future__ import annotations

import numpy as np

from lab.server import render
from lab.server.help import HELP_MARKDOWN


def _chip(rgb) -> str:
    return f"`{render.hex_color(rgb)}`"


def test_help_has_a_section_for_every_tab():
    for section in ("**The room.**", "**The tree.**", "**Race.**", "**Replay.**", "**Export.**",
                    "**Train.**"):  # fmt: skip
        assert section in HELP_MARKDOWN, section


def test_every_key_colour_is_in_the_help_with_its_meaning():
    for key in (render.OVERLAY_KEY, render.HEATMAP_KEY, render.SCENE_KEY):
        for rgb, meaning in key:
            assert f"| {_chip(rgb)} | {meaning} |" in HELP_MARKDOWN
    for rgb, word in zip(render.LANE_RGB, render.LANE_NAMES):
        assert _chip(rgb) in HELP_MARKDOWN and f"({word})" in HELP_MARKDOWN


def _colours(img: np.ndarray) -> set[tuple[int, ...]]:
    return {tuple(int(v) for v in c) for c in img.reshape(-1, img.shape[-1])}


def test_the_maps_are_drawn_in_the_overlay_key_colours_only():
    """Each map the renderer draws (marker aside) uses exactly the colours the key explains."""
    key = {tuple(rgb) for rgb, _ in render.OVERLAY_KEY}
    obstacle = np.array([[1, 0, 0, 0]], bool)
    explored = np.array([[0, 1, 1, 0]], bool)
    visited = np.array([[0, 0, 1, 0]], bool)
    explorable = np.array([[0, 1, 0, 1]], bool)
    sensor = render.sensor_map_rgb(obstacle, explored, visited)
    truth = render.truth_map_rgb(obstacle, explorable, explored)
    assert _colours(sensor) == {render.OBSTACLE_RGB, render.FREE_RGB, render.VISITED_RGB,
                                render.UNKNOWN_RGB}  # fmt: skip
    assert _colours(truth) <= key and render.EXPLORABLE_RGB in _colours(truth)
    pred = render.predicted_map_rgb(np.stack([obstacle, explored]).astype(np.float32))
    assert _colours(pred) <= key
    frame = (0.0, 0.0, 4.0)
    blank = np.full((60, 60, 3), 255, np.uint8)
    assert render.ROBOT_RGB in _colours(render.draw_pose(blank, np.array([2.0, 2.0, 0.0]), frame))


def test_the_heatmap_is_drawn_in_the_heatmap_key_colours():
    weights = np.array([0.0, 1e-6, 1.0, 0.5])
    valid = np.array([True, True, True, False])
    img = render.heatmap_rgba(weights, 2, valid, cell_px=1)[::-1].reshape(4, 4)  # cell order
    key = dict((name, tuple(rgb)) for name, (rgb, _) in zip(("low", "high", "bad"),
                                                           render.HEATMAP_KEY))  # fmt: skip
    assert tuple(img[2, :3]) == key["high"]
    np.testing.assert_allclose(img[1, :3], key["low"], atol=1)
    assert tuple(img[3, :3]) == key["bad"]
    assert img[0, 3] == 0  # never visited: clear


def test_the_3d_nodes_use_the_scene_key_colours():
    import viser

    from lab.server.scene3d import SceneLayer

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        layer = SceneLayer(server, 1.25)
        key = [tuple(rgb) for rgb, _ in render.SCENE_KEY]
        assert tuple(layer.robot.color) == tuple(layer.pin.color) == key[0]
        assert tuple(layer.frustum.color) == key[0]
        assert np.all(np.asarray(layer.trajectory.colors).reshape(-1, 3) == key[1])
        assert np.all(np.asarray(layer.path.colors).reshape(-1, 3) == key[2])
        assert tuple(layer.goal.color) == key[2] and tuple(layer.choice.color) == key[3]
        assert tuple(layer.imagined.color) == key[4]
    finally:
        server.stop()
