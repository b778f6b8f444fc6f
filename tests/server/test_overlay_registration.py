"""Floor overlays are registered to the scene: a marked scene cell lands, on the 3D floor and
in the 2-D panel, at the world point the scene itself gives that cell.

Worked through the pure converters (`render` to a top-is-up panel image, `scene3d` to the
floor texture and viser's placement of its pixels) on a non-square scene whose marked cell is
off every axis of symmetry, on the bundled cosy-flat, and for the goal heatmap.
"""

from __future__ import annotations

import numpy as np
import pytest

from lab.scenes import finalize_scene, load_scene
from lab.scenes.scene import FREE, OBSTACLE
from lab.server import render
from lab.server.scene3d import (
    Z_MAP,
    SceneLayer,
    floor_pixel_xy,
    floor_placement,
    floor_texture,
    overview_camera,
)
from lab.sim.mapframe import MapFrame


def _marked(img: np.ndarray, rgb: tuple[int, int, int]) -> tuple[float, float]:
    """Mean (row, col) of the pixels of colour ``rgb`` in ``[H, W, 3]``; fails if none."""
    rows, cols = np.nonzero(np.all(img == np.asarray(rgb, np.uint8), axis=-1))
    assert rows.size, f"no pixel of colour {rgb}"
    return float(rows.mean()), float(cols.mean())


def _panel_pixel_xy(frame, n: int, row: float, col: float) -> tuple[float, float]:
    """World (x, y) of a pixel centre of an n x n 2-D panel image (the inverse of
    `render.frame_to_pixel`, written out)."""
    x0, y0, side = frame
    return x0 + (col + 0.5) * side / n, y0 + side - (row + 0.5) * side / n


@pytest.fixture(scope="module")
def wide_scene():
    """A 30 x 50-cell room (taller than wide is the other test) with its origin off zero and
    one obstacle cell in its lower-right part."""
    grid = np.full((30, 50), FREE, np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = OBSTACLE
    grid[6, 41] = OBSTACLE
    return finalize_scene("wide", "test", grid, origin=(1.3, -0.7))


def test_marked_cell_of_a_non_square_scene_lies_where_the_scene_puts_it(wide_scene):
    scene = wide_scene
    frame = MapFrame.of(scene, 4).as_tuple()
    m = max(scene.shape)  # one map cell per scene cell
    mark = np.zeros(scene.shape, bool)
    mark[6, 41] = True
    explorable = render.resample_to_frame(scene.explorable, scene.origin, scene.resolution,
                                          frame, m)  # fmt: skip
    obstacle = render.resample_to_frame(mark, scene.origin, scene.resolution, frame, m)
    panel = render.to_display(render.truth_map_rgb(obstacle, explorable))
    want = np.array(scene.cell_to_world(6, 41), np.float64)
    # the 2-D panel (north up) ...
    row, col = _marked(panel, render.OBSTACLE_RGB)
    np.testing.assert_allclose(_panel_pixel_xy(frame, panel.shape[0], row, col), want, atol=1e-9)
    # ... and the 3D floor show the same world point
    texture = floor_texture(panel)
    row, col = _marked(texture, render.OBSTACLE_RGB)
    np.testing.assert_allclose(floor_pixel_xy(frame, texture.shape, row, col), want, atol=1e-9)
    # the robot marker the panel draws at that point is on it too
    px, py = render.frame_to_pixel(frame, panel.shape[0], *want)
    assert np.all(panel[int(py), int(px)] == render.OBSTACLE_RGB)


def test_sensor_map_of_cosy_flat_is_registered():
    """cosy-flat is 240 x 188 cells and not symmetric; the robot's own map (`MapFrame.resample`,
    the sensor map's path) puts a marked cell under the same world point on the floor."""
    scene = load_scene("cosy-flat")
    assert scene.shape[0] != scene.shape[1]
    mf = MapFrame.of(scene, 10)
    mark = np.zeros(scene.shape, bool)
    r, c = 37, 150  # in the lower-right quarter of the scene grid
    mark[r, c] = True
    m = 120
    obstacle = mf.resample([mark], m)[0]
    empty = np.zeros_like(obstacle)
    texture = floor_texture(render.to_display(render.sensor_map_rgb(obstacle, empty)))
    row, col = _marked(texture, render.OBSTACLE_RGB)
    got = floor_pixel_xy(mf.as_tuple(), texture.shape, row, col)
    cell_m = mf.side / m  # one map cell: where pooling puts the marked scene cell
    np.testing.assert_allclose(got, scene.cell_to_world(r, c), atol=cell_m)
    # a flipped floor would put it ~ side - 2 y away, in the other half of the flat
    assert abs(got[1] - (mf.y0 + mf.side - (scene.cell_to_world(r, c)[1] - mf.y0))) > 3.0


def test_heatmap_cell_is_the_goal_cell_under_it(wide_scene):
    mf = MapFrame.of(wide_scene, 4)
    x, y = wide_scene.cell_to_world(6, 41)
    goal = mf.goal_of_xy(x, y)
    weights = np.zeros(16)
    weights[goal] = 1.0
    texture = floor_texture(render.heatmap_rgba(weights, 4))
    rows, cols = np.nonzero(texture[..., 3] == texture[..., 3].max())
    got = floor_pixel_xy(mf.as_tuple(), texture.shape, rows.mean(), cols.mean())
    np.testing.assert_allclose(got, mf.cell_center(goal), atol=1e-9)
    assert mf.goal_of_xy(*got) == goal


def test_scene_layer_lays_every_overlay_through_the_converter(wide_scene):
    """The page's layer places each overlay and the heatmap by `floor_placement` and shows
    the panels' images turned over by `floor_texture`."""
    import viser

    from lab.scenes import scene_mesh

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        layer = SceneLayer(server, 1.25)
        frame = MapFrame.of(wide_scene, 4).as_tuple()
        layer.set_scene(wide_scene.name, scene_mesh(wide_scene), frame, 4)
        panel = np.zeros((60, 60, 3), np.uint8)
        panel[:20] = render.OBSTACLE_RGB  # the top (north) third
        snap = {"weights": np.eye(16)[3], "goals": 4, "valid_goals": None}
        layer.update_images(snap, panel, panel, panel)
        layer.show_imagined(panel, None)
        at, width, height = floor_placement(frame, Z_MAP)
        for name, handle in layer.overlays.items():
            np.testing.assert_array_equal(handle.image, floor_texture(panel), err_msg=name)
            np.testing.assert_allclose(handle.position, at)
            assert (handle.render_width, handle.render_height) == (width, height)
        np.testing.assert_array_equal(
            layer.heatmap.image, floor_texture(render.heatmap_rgba(snap["weights"], 4))
        )
        np.testing.assert_allclose(layer.heatmap.position[:2], at[:2])
        # the page's camera is the one convention the export also uses
        position, look_at, up = overview_camera(frame)
        np.testing.assert_allclose(server.initial_camera.position, position)
        np.testing.assert_allclose(server.initial_camera.look_at, look_at)
        np.testing.assert_allclose(server.initial_camera.up, up)
    finally:
        server.stop()
