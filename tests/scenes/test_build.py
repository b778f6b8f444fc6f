import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lab.scenes import FREE, OBSTACLE, UNKNOWN, SceneError, finalize_scene, safe_name
from lab.scenes.build import check_resolution

from .conftest import check_reachability


def two_rooms() -> np.ndarray:
    g = np.zeros((100, 140), np.uint8)  # 7 m x 5 m, free to the edge (finalize walls it)
    g[:, 70] = OBSTACLE
    g[40:60, 70] = FREE  # 1 m door
    return g


def test_defaults_and_border():
    s = finalize_scene("Two Rooms!", "test", two_rooms())
    assert s.name == "two-rooms"
    assert s.grid.dtype == np.uint8 and s.heights.dtype == np.float32 and s.colors.dtype == np.uint8
    ring = np.concatenate([s.grid[0], s.grid[-1], s.grid[:, 0], s.grid[:, -1]])
    assert (ring != FREE).all()
    assert (s.heights[s.grid == FREE] == 0).all() and (s.heights[s.grid == OBSTACLE] == 2.5).all()
    assert 1 <= len(s.start_poses) <= 16 and s.start_poses.shape[1] == 3
    assert np.all(np.abs(s.start_poses[:, 2]) <= np.pi + 1e-6)
    assert not s.grid.flags.writeable and not s.explorable.flags.writeable
    check_reachability(s)
    # Both rooms (through the door) count: about 2 x (3.5 - 2*0.15) x (5 - 2*0.15) m^2.
    assert 25 < s.explorable_m2 < 32


def test_unknown_is_solid_and_never_explorable():
    g = two_rooms()
    g[10:30, 10:30] = UNKNOWN
    s = finalize_scene("u", "test", g)
    assert not s.explorable[g == UNKNOWN].any()
    assert (s.heights[s.grid == UNKNOWN] == s.wall_height).all()


def test_given_start_poses_pick_their_region():
    g = two_rooms()
    g[40:60, 70] = OBSTACLE  # close the door: two regions
    right = finalize_scene("r", "test", g, start_poses=[(5.0, 2.5, 0.0)])
    assert right.explorable[:, 71:].any() and not right.explorable[:, :70].any()
    check_reachability(right)
    with pytest.raises(SceneError, match="separate regions"):
        finalize_scene("r", "test", g, start_poses=[(5.0, 2.5, 0.0), (1.0, 2.5, 0.0)])
    with pytest.raises(SceneError, match="not on free space"):
        finalize_scene("r", "test", g, start_poses=[(3.52, 2.5, 0.0)])
    with pytest.raises(SceneError, match="outside"):
        finalize_scene("r", "test", g, start_poses=[(50.0, 2.5, 0.0)])


@pytest.mark.parametrize("kwargs, message", [
    (dict(grid=np.zeros((5,), np.uint8)), "2-D"),
    (dict(grid=np.full((50, 50), 7, np.uint8)), "other than 0"),
    (dict(grid=np.zeros((50, 50), bool)), "dtype"),
    (dict(grid=np.ones((50, 50), np.uint8)), "no explorable space"),
    (dict(grid=np.zeros((30, 30), np.uint8)), "only"),
    (dict(grid=np.zeros((1020, 40), np.uint8)), "larger than"),
    (dict(grid=np.zeros((50, 50), np.uint8), heights=np.zeros((3, 3))), "heights shape"),
    (dict(grid=np.zeros((50, 50), np.uint8), heights=np.full((50, 50), np.nan)), "NaN"),
    (dict(grid=np.zeros((50, 50), np.uint8), colors=np.zeros((50, 50))), "colors shape"),
    (dict(grid=np.zeros((50, 50), np.uint8), resolution=0.0), "resolution"),
    (dict(grid=np.zeros((50, 50), np.uint8), wall_height=-1), "wall height"),
])
def test_bad_layers(kwargs, message):
    with pytest.raises(SceneError, match=message):
        finalize_scene("bad", "test", **kwargs)


def test_max_extent_is_a_setting():
    g = np.zeros((100, 300), np.uint8)  # 15 m x 5 m
    finalize_scene("ok", "test", g)
    with pytest.raises(SceneError, match="10 m x 10 m limit"):
        finalize_scene("big", "test", g, max_extent_m=10)


@pytest.mark.parametrize("value", [0, -0.05, float("nan"), float("inf"), 1.5, "abc", None])
def test_nonsense_resolution(value):
    with pytest.raises(SceneError, match="resolution"):
        check_resolution(value)


@pytest.mark.parametrize("raw, clean", [("My Flat", "my-flat"),
                                        ("../../etc/passwd", "etc-passwd"), ("a/b\\c", "a-b-c"),
                                        ("x" * 200, "x" * 64), ("Ok_1", "ok_1")])
def test_safe_name(raw, clean):
    assert safe_name(raw) == clean


@pytest.mark.parametrize("raw", ["", "..", "/", "???"])
def test_unusable_names(raw):
    with pytest.raises(SceneError, match="usable"):
        safe_name(raw)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.02, 0.3))
def test_traversable_matches_disk_geometry(seed, density):
    from lab.scenes import traversable_mask

    from .conftest import robot_fits

    rng = np.random.default_rng(seed)
    grid = np.where(rng.random((40, 50)) < density, rng.choice([OBSTACLE, UNKNOWN], (40, 50)), FREE)
    np.testing.assert_array_equal(traversable_mask(grid.astype(np.uint8)), robot_fits(grid, 0.05))
