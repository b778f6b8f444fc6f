"""The `Scene` type: an occupancy grid with its metric frame, geometry and render mesh.

Frame convention (used by every package): cell ``(i, j)`` (row, column) covers
``x in [ox + j*res, ox + (j+1)*res)`` and ``y in [oy + i*res, oy + (i+1)*res)``, where
``(ox, oy) = scene.origin``. Row 0 is the *lowest* y. Headings are radians from +x, CCW.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # trimesh is heavy; only needed when a mesh is built or loaded.
    import trimesh

FREE, OBSTACLE, UNKNOWN = 0, 1, 2
RESOLUTION = 0.05  # metres per cell
ROBOT_RADIUS = 0.10  # metres
CAMERA_HEIGHT = 1.25  # metres
OBSTACLE_BAND = (0.25, 1.5)  # metres above the floor that count as obstacle
DEFAULT_WALL_HEIGHT = 2.5  # metres


class SceneError(ValueError):
    """A scene could not be built, imported or loaded; the message names the problem."""


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """One explorable indoor scene.

    Attributes:
      name: short identifier (safe file name).
      source: where it came from, e.g. ``"bundled"``, ``"generated:train:17"``,
        ``"floorplan:plan.png"``, ``"rosmap:lse_arena.yaml"``, ``"mesh:room.glb"``.
      grid: ``[H, W] uint8`` of FREE / OBSTACLE / UNKNOWN.
      origin: world ``(x, y)`` in metres of the outer corner of cell (0, 0).
      resolution: metres per cell (0.05 for every scene the lab builds).
      heights: ``[H, W] float32``, top of the geometry standing in each cell, in metres
        above the floor: 0 on open floor, ``wall_height`` for walls and unknown, the
        furniture height elsewhere (tables < camera height < shelves).
      colors: ``[H, W, 3] uint8``: the colour of what stands in the cell (wall or furniture),
        or the floor colour for free cells.
      explorable: ``[H, W] bool``, free cells reachable from the start poses by a robot of
        radius ROBOT_RADIUS (the coverage normaliser).
      start_poses: ``[N, 3] float32`` valid ``(x, y, heading)`` start poses, N >= 1.
      wall_height: metres.
      mesh: renderable ``trimesh.Trimesh`` (or Scene) with colours; for imported meshes
        the original geometry. ``None`` means "build it from the grid on demand".
    """

    name: str
    source: str
    grid: np.ndarray
    origin: tuple[float, float]
    resolution: float
    heights: np.ndarray
    colors: np.ndarray
    explorable: np.ndarray
    start_poses: np.ndarray
    wall_height: float = DEFAULT_WALL_HEIGHT
    mesh: "trimesh.Trimesh | trimesh.Scene | None" = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape  # type: ignore[return-value]

    @property
    def extent_m(self) -> tuple[float, float]:
        """(width along x, height along y) in metres."""
        h, w = self.grid.shape
        return w * self.resolution, h * self.resolution

    @property
    def explorable_m2(self) -> float:
        return float(self.explorable.sum()) * self.resolution**2

    def world_to_cell(self, x, y):
        """Metric ``(x, y)`` -> integer ``(row, col)``; works on arrays."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def cell_to_world(self, row, col):
        """Cell ``(row, col)`` -> metric ``(x, y)`` of its centre; works on arrays."""
        x = self.origin[0] + (np.asarray(col) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(row) + 0.5) * self.resolution
        return x, y
