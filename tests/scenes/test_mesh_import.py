import numpy as np
import pytest
import trimesh
from scipy import ndimage

from lab.scenes import FREE, OBSTACLE, SceneError, import_scene, load_scene, scene_mesh
from lab.scenes.mesh_import import find_floor

from .conftest import check_reachability


def box(ext, center, rgb):
    b = trimesh.creation.box(extents=ext)
    b.apply_translation(center)
    b.visual.face_colors = list(rgb) + [255]
    return b


FLOOR_Z = 0.3  # the mesh's floor is not at z = 0: the importer must find it


def room() -> trimesh.Trimesh:
    """A 6 m x 5 m room on a floor at z = 0.3: walls, a table (0.75 m), a shelf (2 m), a rug
    (below the band) and a lamp (above it)."""
    z = FLOOR_Z
    return trimesh.util.concatenate([
        box((6, 5, 0.1), (3, 2.5, z - 0.05), (200, 180, 150)),
        box((6, 0.2, 2.5), (3, 0.1, z + 1.25), (220, 220, 220)),
        box((6, 0.2, 2.5), (3, 4.9, z + 1.25), (220, 220, 220)),
        box((0.2, 5, 2.5), (0.1, 2.5, z + 1.25), (100, 150, 220)),
        box((0.2, 5, 2.5), (5.9, 2.5, z + 1.25), (100, 150, 220)),
        box((1.2, 0.8, 0.75), (3.0, 2.5, z + 0.375), (120, 80, 40)),
        box((0.4, 1.5, 2.0), (0.4, 3.5, z + 1.0), (60, 60, 60)),
        box((1.5, 1.0, 0.02), (4.5, 1.2, z + 0.01), (180, 40, 40)),
        box((0.5, 0.5, 0.3), (4.5, 3.5, z + 2.0), (250, 250, 200)),
    ])


def expected_obstacle(scene) -> np.ndarray:
    """Cells whose centre lies inside a wall, the table or the shelf footprint."""
    rows, cols = np.indices(scene.shape)
    x, y = scene.cell_to_world(rows, cols)
    inside = lambda x0, x1, y0, y1: (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)  # noqa: E731
    occ = inside(0, 6, 0, 0.2) | inside(0, 6, 4.8, 5) | inside(0, 0.2, 0, 5) | inside(5.8, 6, 0, 5)
    occ |= inside(2.4, 3.6, 2.1, 2.9) | inside(0.2, 0.6, 2.75, 4.25)
    return occ


def within_a_cell(a: np.ndarray, b: np.ndarray) -> bool:
    grow = np.ones((3, 3), bool)
    return bool((a <= ndimage.binary_dilation(b, grow)).all()
                and (b <= ndimage.binary_dilation(a, grow)).all())


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    mesh = room()
    out = {}
    for ext in ("obj", "glb", "ply", "stl"):
        path = folder / f"room.{ext}"
        mesh.export(path)
        out[ext] = path
    return out


def test_find_floor():
    assert find_floor(room()) == pytest.approx(FLOOR_Z, abs=1e-3)


@pytest.mark.parametrize("ext", ["obj", "glb", "ply", "stl"])
def test_round_trip_occupancy(exported, ext):
    scene = import_scene(exported[ext], save=False)
    assert scene.source == f"mesh:room.{ext}"
    # Inside the mesh's footprint (the importer walls the outside), obstacles are where the
    # geometry crosses the 0.25-1.5 m band, to within a cell.
    rows, cols = np.indices(scene.shape)
    x, y = scene.cell_to_world(rows, cols)
    window = (x > -0.05) & (x < 6.05) & (y > -0.05) & (y < 5.05)
    got = (scene.grid == OBSTACLE) & window
    assert within_a_cell(got, expected_obstacle(scene) & window)
    assert (scene.grid[~window] != FREE).all()
    # Rug and lamp are not obstacles: the floor under them is explorable.
    r, c = scene.world_to_cell(np.array([4.5, 4.5]), np.array([1.2, 3.5]))
    assert scene.explorable[r, c].all()
    # Heights: tops of what stands there, floor re-based to 0.
    r, c = scene.world_to_cell(np.array([3.0, 0.4, 3.0]), np.array([2.5, 3.5, 0.1]))
    assert scene.heights[r, c] == pytest.approx([0.75, 2.0, 2.5], abs=0.02)
    assert 20 < scene.explorable_m2 < 24
    check_reachability(scene)
    # The original mesh is kept for rendering, floor at z = 0.
    mesh = scene_mesh(scene)
    assert (mesh.bounds[0, 2] == pytest.approx(-0.1, abs=1e-3)
            and mesh.bounds[1, 2] == pytest.approx(2.5))


def test_formats_agree(exported):
    grids = {ext: import_scene(p, save=False).grid for ext, p in exported.items()}
    for ext, g in grids.items():
        assert g.shape == grids["glb"].shape
        assert within_a_cell(g == OBSTACLE, grids["glb"] == OBSTACLE), ext


def test_colours_from_mesh(exported):
    scene = import_scene(exported["glb"], save=False)
    r, c = scene.world_to_cell(np.array([3.0, 4.5, 1.5]), np.array([2.5, 1.2, 1.5]))
    np.testing.assert_array_equal(scene.colors[r, c],
                                  [(120, 80, 40), (180, 40, 40), (200, 180, 150)])
    plain = import_scene(exported["stl"], save=False)  # STL has no colours: neutral defaults
    assert len(np.unique(plain.colors[plain.grid == FREE], axis=0)) == 1


def test_y_up(tmp_path):
    mesh = room()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z -> y
    path = tmp_path / "yup.glb"
    mesh.export(path)
    z_up = import_scene(tmp_path / "yup.glb", y_up=True, save=False)
    ref = room()
    ref.export(tmp_path / "zup.glb")
    plain = import_scene(tmp_path / "zup.glb", save=False)
    assert z_up.shape == plain.shape
    assert within_a_cell(z_up.grid == OBSTACLE, plain.grid == OBSTACLE)


def test_saved_mesh_scene_round_trips(exported, lab_home):
    scene = import_scene(exported["ply"], name="my room")
    assert (lab_home / "scenes" / "my-room.npz").is_file()
    again = load_scene("my-room")
    np.testing.assert_array_equal(again.grid, scene.grid)
    np.testing.assert_allclose(again.heights, scene.heights, atol=0.01)
    np.testing.assert_array_equal(again.colors, scene.colors)
    a, b = scene_mesh(scene), scene_mesh(again)
    np.testing.assert_allclose(a.bounds, b.bounds, atol=1e-5)
    assert len(b.faces) == len(a.faces) and b.visual.kind in ("face", "vertex")


def test_empty_and_corrupt_meshes(tmp_path, lab_home):
    (tmp_path / "empty.obj").write_text("# nothing here\nv 0 0 0\nv 1 0 0\n")
    (tmp_path / "junk.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    (tmp_path / "junk.ply").write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n"
    )
    for name, message in [("empty.obj", "empty|cannot read"), ("junk.glb", "cannot read|empty"),
                          ("junk.ply", "cannot read|empty")]:
        with pytest.raises(SceneError, match=message):
            import_scene(tmp_path / name)
    assert not lab_home.exists() or not any(lab_home.rglob("*"))


def test_mesh_too_large(tmp_path):
    big = room()
    big.apply_scale(10.0)  # 60 m x 50 m: e.g. a mesh in decimetres
    big.export(tmp_path / "big.glb")
    with pytest.raises(SceneError, match="larger than"):
        import_scene(tmp_path / "big.glb", save=False)
