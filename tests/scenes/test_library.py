import io
import json
import zipfile

import cv2
import numpy as np
import pytest

from lab import paths
from lab.scenes import (
    BUNDLED,
    DEFAULT_SCENE,
    SMALL_SCENE,
    Scene,
    SceneError,
    finalize_scene,
    import_scene,
    import_scene_bytes,
    list_scenes,
    load_scene,
    preview_image,
    scene_mesh,
)
from lab.scenes.bundle import RECIPES
from lab.scenes.storage import scene_to_bytes

from .conftest import DATA, check_reachability, files_under
from .test_floorplan import draw_plan


def png_bytes(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def test_bundled_scenes(lab_home):
    assert len(BUNDLED) >= 8 and DEFAULT_SCENE in BUNDLED and SMALL_SCENE in BUNDLED
    areas, shapes = {}, set()
    for name in BUNDLED:
        assert (paths.BUNDLED_SCENES_DIR / f"{name}.npz").is_file()
        s = load_scene(name)
        assert isinstance(s, Scene) and s.name == name and s.source.startswith(("bundled", "mesh:"))
        check_reachability(s)
        areas[name] = s.explorable_m2
        shapes.add(s.shape)
    assert len(shapes) == len(BUNDLED)  # different sizes and shapes
    assert 60 <= areas[DEFAULT_SCENE] <= 90
    assert 25 <= areas[SMALL_SCENE] <= 35
    assert max(areas.values()) > 100
    assert load_scene("mesh-loft").mesh is not None  # an imported mesh, kept through the file


def test_bundled_files_are_reproducible(tmp_path):
    for name in ("studio", "cosy-flat", "lse-arena"):
        assert scene_to_bytes(RECIPES[name]()) == (
            paths.BUNDLED_SCENES_DIR / f"{name}.npz"
        ).read_bytes(), name


def test_list_scenes_shape(lab_home, tmp_path):
    entries = list_scenes()
    assert [e["name"] for e in entries] == BUNDLED
    for e in entries:
        assert isinstance(e["name"], str) and isinstance(e["source"], str)
        assert isinstance(e["explorable_m2"], float) and e["explorable_m2"] > 2
        assert e["origin"] == "bundled"
    assert sum(e["default"] for e in entries) == 1
    json.dumps(entries)  # JSON-serialisable
    plan = tmp_path / "plan.png"
    cv2.imwrite(str(plan), draw_plan(20))
    import_scene(plan, name="Flat 2")
    entries = list_scenes()
    assert entries[-1]["name"] == "flat-2" and entries[-1]["origin"] == "user"
    assert entries[-1]["source"] == "floorplan:plan.png"


def test_load_scene_refs(lab_home, tmp_path):
    assert load_scene("train-3").name == "train-3"
    assert load_scene("office-12").source == "generated:office:12"
    plan = tmp_path / "p.png"
    cv2.imwrite(str(plan), draw_plan(20))
    assert load_scene(str(plan)).source == "floorplan:p.png"  # importable file, not saved
    assert not files_under(lab_home)
    saved = tmp_path / "x.npz"
    saved.write_bytes(scene_to_bytes(load_scene("studio")))
    assert np.array_equal(load_scene(saved).grid, load_scene("studio").grid)
    with pytest.raises(SceneError, match="no scene or file"):
        load_scene("no-such-scene")


def test_user_scene_names_and_overwrite(lab_home, tmp_path):
    plan = tmp_path / "plan.png"
    cv2.imwrite(str(plan), draw_plan(20))
    s = import_scene(plan, name="../../evil/../name")
    assert s.name == "evil-name"
    assert files_under(lab_home) == [lab_home / "scenes" / "evil-name.npz"]
    before = (lab_home / "scenes" / "evil-name.npz").read_bytes()
    with pytest.raises(SceneError, match="already exists"):
        import_scene(plan, name="evil-name", resolution=0.04)
    assert (lab_home / "scenes" / "evil-name.npz").read_bytes() == before
    import_scene(plan, name="evil-name", resolution=0.04, force=True)
    assert (lab_home / "scenes" / "evil-name.npz").read_bytes() != before
    for taken in ("studio", "train-5"):
        with pytest.raises(SceneError, match="choose another"):
            import_scene(plan, name=taken)
    assert [p.name for p in files_under(lab_home)] == ["evil-name.npz"]


def test_import_bytes(lab_home, tmp_path):
    data = png_bytes(draw_plan(20))
    s = import_scene_bytes("C:\\Users\\me\\My Plan.png", data)
    assert s.name == "my-plan" and s.source == "floorplan:My Plan.png"
    assert load_scene("my-plan").explorable_m2 == pytest.approx(s.explorable_m2)
    # A zip holding a ROS yaml and its image.
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.write(DATA / "lse_arena.yaml", "maps/lse_arena.yaml")
        zf.write(DATA / "lse_arena.pgm", "maps/lse_arena.pgm")
    z = import_scene_bytes("arena.zip", buf.getvalue(), save=False)
    assert z.source == "rosmap:arena.zip" and 7 < z.explorable_m2 < 12
    # Meshes.
    import trimesh

    from .test_mesh_import import room
    glb = trimesh.Scene(room()).export(file_type="glb")
    m = import_scene_bytes("room.glb", glb, name="uploaded room", save=False)
    assert m.name == "uploaded-room" and m.mesh is not None and 20 < m.explorable_m2 < 24


def test_previews_and_meshes():
    for name in ("studio", "open-plan", "mesh-loft"):
        s = load_scene(name)
        img = preview_image(s)
        assert img.shape == s.shape + (3,) and img.dtype == np.uint8
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 5
        mesh = scene_mesh(s)
        assert scene_mesh(s) is mesh  # cached
        assert len(mesh.faces) < 20_000
        lo, hi = mesh.bounds
        assert lo[2] >= -0.11 and hi[2] == pytest.approx(s.wall_height, abs=0.3)
    studio = load_scene("studio")
    mesh = scene_mesh(studio)
    assert mesh.visual.kind == "face"
    assert len(np.unique(mesh.visual.face_colors, axis=0)) > 4
    # Preview is north-up: a red box near the lowest y shows near the image's bottom.
    grid = np.zeros((60, 80), np.uint8)
    heights = np.zeros(grid.shape, np.float32)
    colors = np.full(grid.shape + (3,), 200, np.uint8)
    grid[5:10, 5:10], heights[5:10, 5:10], colors[5:10, 5:10] = 1, 0.5, (255, 0, 0)
    img = preview_image(finalize_scene("p", "test", grid, heights, colors))
    rows, cols = np.nonzero((img[..., 0] > 100) & (img[..., 1] < 50))
    assert rows.min() >= 60 - 10 and rows.max() <= 60 - 6 and cols.min() >= 5 and cols.max() < 10
