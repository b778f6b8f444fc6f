"""Hand-made scenes with known geometry for the simulator tests."""

from __future__ import annotations

import numpy as np
import pytest

from lab.scenes import FREE, OBSTACLE, finalize_scene


def box_room(inner_cells: int = 80, wall: int = 2, wall_height: float = 2.5):
    """A square room: `inner_cells` free cells a side inside `wall`-thick walls, origin (0, 0)."""
    n = inner_cells + 2 * wall
    grid = np.full((n, n), OBSTACLE, np.uint8)
    grid[wall : wall + inner_cells, wall : wall + inner_cells] = FREE
    return finalize_scene("box", "test:box", grid, wall_height=wall_height)


def two_rooms(door: bool = True):
    """Two 3 m x 3 m rooms side by side (x), a 1 m door between them, a table and a shelf."""
    grid = np.full((64, 128), OBSTACLE, np.uint8)
    heights = np.zeros(grid.shape, np.float32)
    grid[2:62, 2:62] = FREE
    grid[2:62, 66:126] = FREE
    if door:
        grid[22:42, 62:66] = FREE
    grid[10:20, 10:24] = OBSTACLE  # a table, below the camera
    heights[10:20, 10:24] = 0.75
    grid[44:60, 100:106] = OBSTACLE  # a shelf, above the camera
    heights[44:60, 100:106] = 1.9
    heights[(grid == OBSTACLE) & (heights == 0)] = 2.5
    starts = [(1.5, 1.5, 0.0)]
    return finalize_scene("two-rooms", "test:two-rooms", grid, heights=heights, start_poses=starts)


@pytest.fixture(scope="session")
def box():
    return box_room()


@pytest.fixture(scope="session")
def rooms():
    return two_rooms()


@pytest.fixture(scope="session")
def closed_rooms():
    return two_rooms(door=False)
