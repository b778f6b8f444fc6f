import shutil

import cv2
import numpy as np
import pytest
from scipy import ndimage

from lab.scenes import FREE, OBSTACLE, UNKNOWN, SceneError, import_scene, traversable_mask
from lab.scenes.rosmap import occupancy_classes

from .conftest import DATA, check_reachability

FOUR = ndimage.generate_binary_structure(2, 1)


def write_map(folder, img, resolution=0.05, origin=(0.0, 0.0, 0.0), negate=0, extra=""):
    cv2.imwrite(str(folder / "m.pgm"), img)
    (folder / "m.yaml").write_text(
        f"image: m.pgm\nresolution: {resolution}\norigin: [{origin[0]}, {origin[1]}, {origin[2]}]\n"
        f"negate: {negate}\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}")
    return folder / "m.yaml"


def test_lse_arena_is_sensible(tmp_path):
    for f in ("lse_arena.yaml", "lse_arena.pgm"):
        shutil.copy(DATA / f, tmp_path / f)
    scene = import_scene(tmp_path / "lse_arena.yaml", save=False)
    assert scene.source == "rosmap:lse_arena.yaml"
    # 4 m x 3 m of map, walls around and a partition: the robot gets most of the free area.
    free_m2 = (scene.grid == FREE).sum() * 0.0025
    assert 7.0 < scene.explorable_m2 < free_m2 <= 12.0
    labels, n = ndimage.label(traversable_mask(scene.grid), structure=FOUR)
    assert n == 1  # one main component, no islands
    assert scene.origin == pytest.approx((-0.1, -0.1))  # the yaml's origin minus the 2-cell wall
    check_reachability(scene)


def test_thresholds_negate_and_flip():
    gray = np.array([[0, 100, 254], [255, 200, 30]], np.float32)
    c = occupancy_classes(gray, negate=False, occupied_thresh=0.65, free_thresh=0.196)
    # Row 0 of the image is the top: it becomes the last row.
    np.testing.assert_array_equal(c, [[FREE, UNKNOWN, OBSTACLE], [OBSTACLE, UNKNOWN, FREE]])
    n = occupancy_classes(gray, negate=True, occupied_thresh=0.65, free_thresh=0.196)
    np.testing.assert_array_equal(n, [[OBSTACLE, OBSTACLE, FREE], [FREE, UNKNOWN, OBSTACLE]])
    raw = occupancy_classes(np.array([[0, 100, 50, 255]], np.float32), False, 0.65, 0.196, "raw")
    np.testing.assert_array_equal(raw, [[FREE, OBSTACLE, UNKNOWN, UNKNOWN]])


def noisy_building(rng: np.random.Generator) -> np.ndarray:
    """A SLAM-like map at 0.05 m: unknown outside, a 10 m x 6 m building with two rooms,
    speckle, walls dotted with free and unknown pixels, a laser streak through a window, and
    free space cut off by the image border on the right."""
    img = np.full((160, 260), 205, np.uint8)  # unknown
    img[20:140, 20:260] = 254  # free, running into the right border
    img[20:24, 20:260] = 0
    img[136:140, 20:260] = 0
    img[20:140, 20:24] = 0
    img[20:140, 120:123] = 0
    img[70:90, 120:123] = 254  # 1 m door
    walls = img == 0
    holes = walls & (rng.random(img.shape) < 0.15)
    img[holes] = rng.choice([254, 205], size=int(holes.sum()))
    free = img == 254
    speckle = free & (rng.random(img.shape) < 0.003)
    img[speckle] = 0
    img[80:82, 0:20] = 254  # laser streak through a window in the left wall
    img[80:82, 20:24] = 254
    return img


def test_noisy_slam_map_imports_sensibly(tmp_path):
    img = noisy_building(np.random.default_rng(0))
    scene = import_scene(write_map(tmp_path, img, origin=(-3.0, -2.0, 0.0)), save=False)
    # The building's free area is ~ 11.8 m x 5.6 m minus walls: expect most of it explorable.
    assert 50 < scene.explorable_m2 < 66
    labels, n = ndimage.label(traversable_mask(scene.grid), structure=FOUR)
    sizes = np.sort(np.bincount(labels.ravel())[1:])[::-1]
    assert sizes[0] == scene.explorable.sum()
    assert sizes[1:].sum() * 0.0025 < 0.5  # no sizeable islands of speckle-free pockets
    # The streak outside the window is not explorable; the border is closed.
    x, y = scene.cell_to_world(*np.nonzero(scene.explorable))
    assert x.min() > -3.0 + 20 * 0.05 and y.min() > -2.0
    ring = np.concatenate([scene.grid[0], scene.grid[-1], scene.grid[:, 0], scene.grid[:, -1]])
    assert (ring != FREE).all()
    # Unknown is never explorable; speckle is gone: small obstacle blobs remain only right
    # next to walls (where they may be part of the wall), none in open floor.
    assert not scene.explorable[scene.grid == UNKNOWN].any()
    blobs, _ = ndimage.label(scene.grid == OBSTACLE, structure=np.ones((3, 3)))
    sizes = np.bincount(blobs.ravel())
    small = (sizes <= 6)[blobs] & (blobs > 0)
    near_big = ndimage.binary_dilation((sizes > 6)[blobs] & (blobs > 0), structure=np.ones((5, 5)))
    assert (small <= near_big).all()
    speckle_in = noisy_building(np.random.default_rng(0)) == 0
    assert speckle_in[24:136, 30:115].sum() > 10  # the input did have speckle in open floor
    check_reachability(scene)


def test_resolution_and_origin_are_honoured(tmp_path):
    img = noisy_building(np.random.default_rng(1))[::2, ::2]  # 0.1 m per pixel
    scene = import_scene(write_map(tmp_path, img, resolution=0.1, origin=(5.0, 7.0, 0.0)),
                         save=False)
    assert scene.resolution == 0.05
    assert 45 < scene.explorable_m2 < 66
    x, y = scene.cell_to_world(*np.nonzero(scene.explorable))
    # The walls are 10 pixels (1 m) in from the lower-left corner, 2 pixels thick.
    assert 5.0 + 1.2 < x.min() < 5.0 + 1.5 and 7.0 + 1.2 < y.min() < 7.0 + 1.5
    # --resolution overrides the yaml: twice the metres per pixel, four times the area.
    big = import_scene(tmp_path / "m.yaml", resolution=0.2, save=False)
    assert big.explorable_m2 > 3 * scene.explorable_m2


@pytest.mark.parametrize("yaml_text, message", [
    ("resolution: 0.05\n", "no 'image'"),
    ("image: [unclosed\n", "not valid YAML"),
    ("image: m.pgm\nresolution: -1\n", "resolution"),
    ("image: m.pgm\nresolution: .nan\n", "resolution"),
    ("image: m.pgm\nresolution: 0.05\norigin: hello\n", "origin"),
    ("image: m.pgm\nresolution: 0.05\nfree_thresh: 0.9\noccupied_thresh: 0.2\n", "thresholds"),
    ("image: m.pgm\nresolution: 0.05\nmode: weird\n", "mode"),
    ("image: nothere.pgm\nresolution: 0.05\n", "does not exist"),
])
def test_bad_yaml(tmp_path, lab_home, yaml_text, message):
    cv2.imwrite(str(tmp_path / "m.pgm"), np.full((60, 60), 254, np.uint8))
    (tmp_path / "m.yaml").write_text(yaml_text)
    with pytest.raises(SceneError, match=message):
        import_scene(tmp_path / "m.yaml")
    assert not lab_home.exists() or not any(lab_home.rglob("*"))


def test_all_unknown_map(tmp_path):
    with pytest.raises(SceneError, match="no known cells"):
        import_scene(write_map(tmp_path, np.full((50, 50), 205, np.uint8)), save=False)
