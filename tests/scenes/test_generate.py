import numpy as np
import pytest
from scipy import ndimage

from lab.scenes import (
    CAMERA_HEIGHT,
    FREE,
    OBSTACLE,
    SPLITS,
    SceneError,
    generate,
    split_scene,
    traversable_mask,
)

from .conftest import check_reachability

SEEDS = [0, 1, 2, 3, 7, 11, 42, 99]
# sha256 of val-0, val-7, test-3 and train-11 (grid, colours, heights), from the generator
# the published val/test figures were measured with
FINGERPRINT = "db87291f1c572a6c"


def same(a, b) -> bool:
    return (np.array_equal(a.grid, b.grid) and np.array_equal(a.heights, b.heights)
            and np.array_equal(a.colors, b.colors) and np.array_equal(a.start_poses, b.start_poses))


def test_deterministic_by_seed():
    for seed in (0, 5, 123):
        assert same(generate(seed), generate(seed))
        assert same(generate(seed, "office"), generate(seed, "office"))
    assert not same(generate(0), generate(1))


def test_splits_are_disjoint_and_fixed():
    sets = {k: set(v) for k, v in SPLITS.items()}
    assert set(sets) == {"train", "val", "test", "hard-train", "hard-val", "hard-test"}
    names = list(sets)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not (sets[a] & sets[b]), (a, b)
    assert len(sets["train"]) >= 1000 and 50 <= len(sets["val"]) <= 1000
    assert len(sets["hard-train"]) >= 1000 and 50 <= len(sets["hard-val"]) <= 1000
    a, b = split_scene("val", 3), split_scene("val", 3 + len(SPLITS["val"]))  # wraps
    assert same(a, b) and a.name == "val-3" and "seed=10003" in a.source
    assert same(a, generate(SPLITS["val"][3]))
    with pytest.raises(SceneError, match="split"):
        split_scene("holdout", 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_scene_properties(seed):
    s = generate(seed)
    assert 25.0 <= s.explorable_m2 <= 150.0
    assert max(s.extent_m) <= 24.0
    ring = np.concatenate([s.grid[0], s.grid[-1], s.grid[:, 0], s.grid[:, -1]])
    assert (ring == OBSTACLE).all()
    check_reachability(s)
    # One connected region: nothing walled off that the robot could fit into.
    labels, n = ndimage.label(traversable_mask(s.grid),
                              structure=ndimage.generate_binary_structure(2, 1))
    sizes = np.bincount(labels.ravel())[1:]
    assert sizes.max() == s.explorable.sum() and (np.sort(sizes)[:-1] * 0.0025 < 1.0).all()


def test_kinds_rooms_furniture_and_colours():
    kinds = {generate(s).source.split(":")[1] for s in range(12)}
    assert kinds == {"apartment", "office"}
    low = tall = 0
    for seed in SEEDS:
        s = generate(seed)
        furniture = (s.grid == OBSTACLE) & (s.heights < s.wall_height - 1e-3)
        low += int((furniture & (s.heights < CAMERA_HEIGHT)).any())
        tall += int((furniture & (s.heights > CAMERA_HEIGHT)).any())
        assert (s.heights[furniture] >= 0.25).all()
        floor_colours = np.unique(s.colors[s.grid == FREE], axis=0)
        assert len(floor_colours) >= 2  # rooms differ
    assert low >= 6 and tall >= 4


def test_doors_are_wide_enough():
    # A robot of radius 0.36 m passes only doors wider than about 0.75 m; it must still reach
    # every room (rooms are told apart by their floor colour).
    for seed in SEEDS:
        s = generate(seed)
        rooms = {tuple(c) for c in s.colors[s.explorable]}
        big = traversable_mask(s.grid, s.resolution, radius=0.36)
        labels, _ = ndimage.label(big, structure=ndimage.generate_binary_structure(2, 1))
        main = labels == np.bincount(labels.ravel())[1:].argmax() + 1
        assert {tuple(c) for c in s.colors[main]} == rooms, seed


@pytest.mark.parametrize("bad", [-1, "x"])
def test_bad_seed(bad):
    with pytest.raises((SceneError, ValueError)):
        generate(bad)


def test_bad_kind():
    with pytest.raises(SceneError, match="kind"):
        generate(0, "castle")


@pytest.mark.parametrize("index", [0, 5, 13])
def test_hard_split_scenes_are_large_complexes(index):
    """150-400 m^2 of floor within the 24 m frame, one connected region, and long enough
    corridors that a room is often several doors from the next."""
    s = split_scene("hard-val", index)
    assert s.name == f"hard-val-{index}"
    assert same(s, generate(SPLITS["hard-val"][index], "complex"))
    assert 150.0 <= s.explorable_m2 <= 400.0
    assert max(s.extent_m) <= 24.0
    check_reachability(s)


def test_a_complex_has_8_to_20_rooms_off_its_corridors():
    from lab.scenes.generator import COMPLEX_ROOMS, _complex_footprint

    for seed in range(40):
        rows, cols, rooms = _complex_footprint(np.random.default_rng(seed))
        corridors = [r for r in rooms if r.corridor]
        assert 1 <= len(corridors) <= 3
        n = len(rooms) - len(corridors)
        assert COMPLEX_ROOMS[0] <= n <= COMPLEX_ROOMS[1], (seed, n)
        # the rooms tile the footprint exactly
        cover = np.zeros((rows, cols), int)
        for r in rooms:
            cover[r.r0:r.r1, r.c0:r.c1] += 1
        assert (cover == 1).all(), seed


def test_the_older_splits_do_not_change():
    """Adding the complex kind leaves every apartment and office as it was (the published
    figures on val and test stand): a fingerprint of a few of them."""
    import hashlib

    digest = hashlib.sha256()
    for split, i in (("val", 0), ("val", 7), ("test", 3), ("train", 11)):
        sc = split_scene(split, i)
        digest.update(sc.grid.tobytes() + sc.colors.tobytes() + sc.heights.tobytes())
    assert digest.hexdigest()[:16] == FINGERPRINT
