import cv2
import numpy as np
import pytest

from lab.scenes import FREE, OBSTACLE, UNKNOWN, SceneError, import_scene

from .conftest import check_reachability


def draw_plan(px_per_m: int) -> np.ndarray:
    """A white page with a 6 m x 4 m flat (two rooms, a 1 m door) drawn in black, 1 m margin."""
    s = px_per_m
    img = np.full((6 * s, 8 * s), 255, np.uint8)
    t = max(1, int(round(0.15 * s)))
    cv2.rectangle(img, (1 * s, 1 * s), (7 * s, 5 * s), 0, thickness=t)
    cv2.line(img, (4 * s, 1 * s), (4 * s, 5 * s), 0, thickness=t)
    cv2.line(img, (4 * s, int(2.5 * s)), (4 * s, int(3.5 * s)), 255, thickness=t + 2)  # door
    return img


def write(tmp_path, img, name="plan.png"):
    path = tmp_path / name
    assert cv2.imwrite(str(path), img)
    return path


def test_image_round_trip(tmp_path, lab_home):
    img = draw_plan(20)  # 0.05 m per pixel
    scene = import_scene(write(tmp_path, img), save=False)
    # The plan (row 0 = top) equals the scene grid flipped (row 0 = bottom), inside the padding.
    walls = (img < 128)[::-1]
    inner = scene.grid[2:-2, 2:-2]
    assert inner.shape == walls.shape
    np.testing.assert_array_equal(inner == OBSTACLE, walls)
    # Floor outside the drawn walls is the outside: unknown (solid), not explorable.
    assert (inner[~walls][:1] == UNKNOWN).all() and inner[10, 10] == UNKNOWN
    assert (inner == FREE).sum() * 0.0025 == pytest.approx(6 * 4 - 0.15 * 16, rel=0.1)
    assert 18 < scene.explorable_m2 < 22
    assert scene.origin == pytest.approx((-0.1, -0.1))
    assert scene.source == "floorplan:plan.png" and scene.name == "plan"
    check_reachability(scene)
    assert not any(lab_home.rglob("*"))  # save=False writes nothing


@pytest.mark.parametrize("mpp", [0.025, 0.1])
def test_metres_per_pixel_is_resampled(tmp_path, mpp):
    img = draw_plan(int(round(1 / mpp)))
    scene = import_scene(write(tmp_path, img), resolution=mpp, save=False)
    assert scene.resolution == 0.05
    assert scene.extent_m == pytest.approx((8.2, 6.2), abs=0.06)
    assert 17 < scene.explorable_m2 < 23


def test_jpg_and_alpha(tmp_path):
    img = draw_plan(20)
    jpg = import_scene(write(tmp_path, img, "plan.jpg"), save=False)
    assert 18 < jpg.explorable_m2 < 22
    rgba = np.dstack([np.zeros_like(img)] * 3 + [255 - img])  # black ink on transparency
    png = import_scene(write(tmp_path, rgba, "ink.png"), save=False)
    assert 18 < png.explorable_m2 < 22


def test_plan_without_enclosing_walls_is_closed_at_the_border(tmp_path):
    img = np.full((80, 100), 255, np.uint8)  # 5 m x 4 m of floor, no walls at all
    scene = import_scene(write(tmp_path, img), save=False)
    ring = np.concatenate([scene.grid[0], scene.grid[-1], scene.grid[:, 0], scene.grid[:, -1]])
    assert (ring != FREE).all()
    assert scene.explorable_m2 == pytest.approx((5 - 0.25) * (4 - 0.25), rel=0.03)


def test_scene_without_space(tmp_path):
    with pytest.raises(SceneError, match="explorable"):
        import_scene(write(tmp_path, np.zeros((100, 100), np.uint8)), save=False)
