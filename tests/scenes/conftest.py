"""Shared fixtures: a private LAB_HOME, an independent reachability check, drawn maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lab.scenes import FREE, ROBOT_RADIUS, Scene

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.fixture
def lab_home(tmp_path, monkeypatch) -> Path:
    home = tmp_path / "labhome"
    monkeypatch.setenv("LAB_HOME", str(home))
    return home


def files_under(path: Path) -> list[Path]:
    return sorted(p for p in path.rglob("*") if p.is_file()) if path.exists() else []


def robot_fits(grid: np.ndarray, resolution: float, radius: float = ROBOT_RADIUS) -> np.ndarray:
    """Free cells whose centre is farther than `radius` from every non-free cell's square,
    computed from the geometry directly (not with the library's distance transform)."""
    h, w = grid.shape
    k = int(np.ceil(radius / resolution)) + 1
    solid = np.pad(grid != FREE, k, constant_values=True)
    fits = grid == FREE
    for di in range(-k, k + 1):
        for dj in range(-k, k + 1):
            gap = np.hypot(max(abs(di) - 0.5, 0.0), max(abs(dj) - 0.5, 0.0)) * resolution
            if gap < radius:
                fits &= ~solid[k + di:k + di + h, k + dj:k + dj + w]
    return fits


def reachable_from(fits: np.ndarray, row: int, col: int) -> np.ndarray:
    """Breadth-first flood (4-neighbour) of `fits` from (row, col), frontier by frontier."""
    seen = np.zeros_like(fits)
    if not fits[row, col]:
        return seen
    seen[row, col] = True
    frontier = seen.copy()
    while frontier.any():
        grow = np.zeros_like(frontier)
        grow[1:] |= frontier[:-1]
        grow[:-1] |= frontier[1:]
        grow[:, 1:] |= frontier[:, :-1]
        grow[:, :-1] |= frontier[:, 1:]
        frontier = grow & fits & ~seen
        seen |= frontier
    return seen


def check_reachability(scene: Scene) -> None:
    """Every explorable cell is reachable from every start pose, and nothing else is."""
    fits = robot_fits(scene.grid, scene.resolution)
    rows, cols = scene.world_to_cell(scene.start_poses[:, 0], scene.start_poses[:, 1])
    reached = reachable_from(fits, int(rows[0]), int(cols[0]))
    np.testing.assert_array_equal(reached, scene.explorable)
    # The graph is undirected: every start pose inside the region reaches all of it.
    assert reached[rows, cols].all()
