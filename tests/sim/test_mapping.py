"""Depth -> maps as ANS builds them, and ANS's coverage formula."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.scenes import FREE
from lab.sim import CELL_AREA, Camera, Mapper, coverage_m2, coverage_ratio


def test_coverage_formula_hand_made():
    explored = np.zeros((4, 5), bool)
    explorable = np.zeros((4, 5), bool)
    explorable[1:3, 1:4] = True  # 6 cells
    explored[0:2, 0:5] = True  # 3 of them explorable
    assert CELL_AREA == pytest.approx(0.0025)
    assert coverage_m2(explored, explorable) == pytest.approx(3 * 0.0025)
    assert coverage_ratio(explored, explorable) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        coverage_ratio(explored, np.zeros_like(explorable))


def test_turning_in_place_maps_the_walls_within_range(box):
    cam = Camera(box, 128)
    m = Mapper(box.shape, box.origin, box.resolution, box.explorable)
    x, y = 2.1, 2.1  # room centre; walls 2 m away, inside the 3.2 m vision range
    for k in range(36):
        _, depth = cam.render((x, y, math.radians(10 * k)), rgb=False)
        m.integrate(depth, (x, y, math.radians(10 * k)))
    solid = box.grid != FREE
    assert not (m.obstacle & ~solid).any()  # never an obstacle on free floor
    inner_face = solid & ~np.all([np.roll(solid, s, a) for s in (1, -1) for a in (0, 1)], axis=0)
    assert (m.obstacle & inner_face).sum() > 0.9 * inner_face.sum()
    # the floor is seen from ~1.25 m out: the ring between that and the walls is explored
    rows, cols = np.nonzero(box.explorable)
    cx, cy = box.cell_to_world(rows, cols)
    r = np.hypot(cx - x, cy - y)
    ring = (r > 1.4) & (np.abs(cx - x) < 1.9) & (np.abs(cy - y) < 1.9)
    assert m.explored[rows[ring], cols[ring]].mean() > 0.9
    blind = r < 1.0  # under and right around the robot
    assert not m.explored[rows[blind], cols[blind]].any()
    assert m.covered_cells == int((m.explored & box.explorable).sum())


def test_far_points_are_dropped(box):
    cam = Camera(box, 128)
    m = Mapper(box.shape, box.origin, box.resolution, box.explorable)
    _, depth = cam.render((0.3, 2.1, 0.0), rgb=False)  # far wall 3.8 m away: beyond 3.2 m
    new = m.integrate(depth, (0.3, 2.1, 0.0))
    assert len(new) == len(np.argwhere(m.obstacle))
    cols = np.nonzero(m.explored.any(axis=0))[0]
    assert cols.max() * box.resolution <= 0.3 + 3.2 * math.sqrt(2) + 0.05
    assert not m.obstacle[:, 80:].any()  # the far wall at x = 4.1 is not mapped
