"""Depth against an analytic box room, and the mesh renderer against the heightfield one."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lab.scenes import CAMERA_HEIGHT, scene_mesh
from lab.sim import Camera, is_mesh_scene

# box(): free interior x, y in [0.1, 4.1) (2-cell walls), wall height 2.5


@pytest.mark.parametrize("size", [128, 256])
def test_depth_facing_a_wall_is_its_distance(box, size):
    cam = Camera(box, size)
    x, y = 1.3, 2.1
    _, depth = cam.render((x, y, 0.0), rgb=False)
    d = 4.1 - x  # the +x wall's face
    c = size // 2
    assert depth.shape == (size, size) and depth.dtype == np.float32
    assert depth[c, c] == pytest.approx(d, abs=2e-3)
    # a plane facing the camera has one z-depth over the columns that see it
    xc = (np.arange(size) + 0.5 - size / 2) / (size / 2)
    lateral = y + (-xc) * d  # where each column's ray meets x = 4.1 (right = -y here)
    sees_wall = (lateral > 0.1 + 1e-3) & (lateral < 4.1 - 1e-3)
    assert np.allclose(depth[c, sees_wall], d, atol=2e-3)


@pytest.mark.parametrize("heading_deg", [17.0, -31.0, 160.0])
def test_depth_of_each_column_at_an_angle(box, heading_deg):
    size = 128
    th = math.radians(heading_deg)
    x, y = 2.0, 2.2
    _, depth = Camera(box, size).render((x, y, th), rgb=False)
    row = size // 2  # just below the horizon: hits walls at any distance in this room
    xc = (np.arange(size) + 0.5 - size / 2) / (size / 2)
    dx = math.cos(th) + xc * math.sin(th)  # ray direction per metre of z-depth
    dy = math.sin(th) - xc * math.cos(th)
    with np.errstate(divide="ignore"):
        tx = np.where(dx > 0, (4.1 - x) / dx, (0.1 - x) / dx)
        ty = np.where(dy > 0, (4.1 - y) / dy, (0.1 - y) / dy)
    expected = np.minimum(np.abs(tx), np.abs(ty))
    assert np.allclose(depth[row], expected, atol=2e-3)


def test_floor_and_ceiling_rows(box):
    size = 128
    _, depth = Camera(box, size).render((0.6, 2.1, 0.0), rgb=False)
    f = size / 2
    for v in (size - 1, size - 10, 100):
        yc = (size / 2 - v - 0.5) / f
        floor_t = CAMERA_HEIGHT / -yc
        if floor_t < 4.1 - 0.6:
            assert depth[v, size // 2] == pytest.approx(floor_t, abs=1e-4)
    for v in (0, 10):
        yc = (size / 2 - v - 0.5) / f
        assert depth[v, size // 2] == pytest.approx((2.5 - CAMERA_HEIGHT) / yc, abs=1e-4)


def test_low_table_top_and_tall_shelf(rooms):
    # facing the table (rows 10-20 -> y in [0.5, 1.0), cols 10-24 -> x in [0.5, 1.2)) from +y
    cam = Camera(rooms, 128)
    rgb, depth = cam.render((0.85, 2.2, -math.pi / 2), rgb=True)
    assert rgb.shape == (128, 128, 3) and rgb.dtype == np.uint8
    c = 64
    # the near face of the table is at y = 1.0, 1.2 m away; its top is at 0.75 m
    v_top_edge = math.ceil(64 - 0.5 - 64 * (0.75 - CAMERA_HEIGHT) / 1.2)
    assert depth[v_top_edge + 2, c] == pytest.approx(1.2, abs=2e-3)
    # just above that edge the rays pass over the table top and land on it farther away
    assert depth[v_top_edge - 2, c] > 1.2


def test_depth_clipped_to_ten_metres():
    from lab.sim.raycast import MAX_DEPTH
    from tests.sim.conftest import box_room

    assert MAX_DEPTH == 10.0
    hall = box_room(inner_cells=320)  # 16 m x 16 m: the far wall is 15.5 m away
    size, x = 128, 0.6
    _, depth = Camera(hall, size).render((x, 8.1, 0.0), rgb=False)
    f, c = size / 2, size // 2
    rows = np.arange(size)
    yc = (size / 2 - rows - 0.5) / f
    with np.errstate(divide="ignore"):
        # unclipped z-depth down the centre column: floor or ceiling, else the far wall
        plane = np.where(yc < 0, CAMERA_HEIGHT / -yc, (2.5 - CAMERA_HEIGHT) / yc)
    true = np.minimum(plane, 16.1 - x)
    far, near = true > 10.0 + 1e-3, true < 10.0 - 1e-3
    assert far.sum() >= 4 and near.sum() >= 4  # the frame holds both kinds of ray
    assert np.all(depth[far, c] == np.float32(MAX_DEPTH))
    np.testing.assert_allclose(depth[near, c], true[near], atol=1e-4)
    assert depth.max() == np.float32(MAX_DEPTH) and depth.min() > 0.0


def test_mesh_renderer_matches_heightfield(rooms):
    mesh_scene = dataclasses.replace(rooms, source="mesh:test", mesh=scene_mesh(rooms))
    assert is_mesh_scene(mesh_scene) and not is_mesh_scene(rooms)
    pose = (1.5, 1.7, 0.4)
    rgb_h, d_h = Camera(rooms, 64).render(pose)
    rgb_m, d_m = Camera(mesh_scene, 64).render(pose)
    assert rgb_m.shape == rgb_h.shape and d_m.shape == d_h.shape
    # no ceiling in the mesh: compare rows below the horizon
    lower = slice(33, 64)
    close = np.isclose(d_h[lower], d_m[lower], atol=5e-3)
    assert close.mean() > 0.97  # edge pixels may hit the other side of a corner


def test_mesh_renderer_keeps_face_colours(rooms):
    """Plain colour visuals (no `to_color`) and baked textures both reach the image."""
    import trimesh

    mesh = scene_mesh(rooms)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=[200, 30, 30, 255])
    pose = (1.5, 1.7, 0.4)
    red = Camera(dataclasses.replace(rooms, source="mesh:red", mesh=mesh), 32).render(pose)[0]
    lower = red[20:].reshape(-1, 3).astype(float)
    assert (lower[:, 0] - lower[:, 1]).mean() > 60  # red, not grey

    uv = np.zeros((len(mesh.vertices), 2))
    tex = np.zeros((4, 4, 3), np.uint8)
    tex[...] = (20, 20, 220)
    from PIL import Image

    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(tex))
    blue = Camera(dataclasses.replace(rooms, source="mesh:blue", mesh=mesh), 32).render(pose)[0]
    lower = blue[20:].reshape(-1, 3).astype(float)
    assert (lower[:, 2] - lower[:, 0]).mean() > 60


def test_bad_frame_size(box):
    with pytest.raises(ValueError, match="frame size"):
        Camera(box, 7)
