"""Regenerate the bundled scenes in lab/assets/scenes/: ``python -m lab.scenes.bundle``.

Deterministic: generated scenes use fixed seeds outside every split, the others are drawn
here or imported from files in the repo, and the saved files are byte-reproducible.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import ndimage

from lab import paths
from lab.scenes.build import finalize_scene
from lab.scenes.generator import SPLITS, generate
from lab.scenes.library import BUNDLED, DEFAULT_SCENE, SMALL_SCENE
from lab.scenes.mesh_import import import_mesh
from lab.scenes.rosmap import import_rosmap
from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, Scene
from lab.scenes.storage import save_scene

RES = RESOLUTION
# A maintainer's tool: lse-arena is rebuilt from the ROS map the tests keep in the checkout.
CHECKOUT = Path(__file__).resolve().parents[2]
_OUTSIDE = (70, 70, 74)


class Plan:
    """A hand-drawn plan in metres: rooms (carved floor), doors, furniture."""

    def __init__(self, width_m: float, height_m: float, wall_height: float = 2.5):
        self.shape = (int(round(height_m / RES)), int(round(width_m / RES)))
        self.grid = np.full(self.shape, OBSTACLE, np.uint8)
        self.heights = np.full(self.shape, wall_height, np.float32)
        self.room_id = np.zeros(self.shape, np.int32)
        self.wall_rgb: list[tuple[int, int, int]] = []
        self.floor_rgb: list[tuple[int, int, int]] = []
        self.furniture: list[tuple[tuple[slice, slice], tuple[int, int, int]]] = []
        self.wall_height = wall_height

    def _sl(self, x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice]:
        return (slice(int(round(y0 / RES)), int(round(y1 / RES))),
                slice(int(round(x0 / RES)), int(round(x1 / RES))))

    def room(self, x0: float, y0: float, x1: float, y1: float, wall: tuple[int, int, int],
             floor: tuple[int, int, int]) -> "Plan":
        sl = self._sl(x0, y0, x1, y1)
        self.grid[sl] = FREE
        self.heights[sl] = 0.0
        self.wall_rgb.append(wall)
        self.floor_rgb.append(floor)
        self.room_id[sl] = len(self.wall_rgb)
        return self

    def door(self, x0: float, y0: float, x1: float, y1: float) -> "Plan":
        sl = self._sl(x0, y0, x1, y1)
        self.grid[sl] = FREE
        self.heights[sl] = 0.0
        return self

    def box(self, x0: float, y0: float, x1: float, y1: float, height: float,
            rgb: tuple[int, int, int]) -> "Plan":
        sl = self._sl(x0, y0, x1, y1)
        self.grid[sl] = OBSTACLE
        self.heights[sl] = height
        self.furniture.append((sl, rgb))
        return self

    def scene(self, name: str, source: str = "bundled") -> Scene:
        idx = ndimage.distance_transform_edt(
            self.room_id == 0, return_distances=False, return_indices=True
        )
        nearest = self.room_id[idx[0], idx[1]] - 1
        walls, floors = np.array(self.wall_rgb, np.uint8), np.array(self.floor_rgb, np.uint8)
        colors = np.where((self.grid == FREE)[..., None], floors[nearest], walls[nearest])
        dist = ndimage.distance_transform_edt(self.room_id == 0)
        colors[(dist * RES > 0.2) & (self.room_id == 0)] = _OUTSIDE
        for sl, rgb in self.furniture:
            colors[sl] = rgb
        return finalize_scene(name, source, self.grid, heights=self.heights, colors=colors,
                              wall_height=self.wall_height)


WOOD, DARK, WHITE, GREY, BLUE, RED, GREEN = ((150, 104, 66), (60, 52, 48), (228, 224, 214),
                                             (128, 128, 134), (62, 90, 140), (160, 58, 48),
                                             (70, 120, 84))


def studio() -> Scene:
    """A ~30 m^2 studio: main room with kitchenette and bed, a small bathroom."""
    p = Plan(8.0, 6.2)
    p.room(0.2, 0.2, 6.0, 6.0, wall=(232, 222, 196), floor=(176, 138, 96))  # main room
    p.room(6.15, 3.4, 7.8, 6.0, wall=(190, 222, 230), floor=(210, 210, 214))  # bathroom
    p.door(6.0, 4.3, 6.15, 5.2)
    p.box(0.2, 4.2, 2.2, 6.0, 0.5, (90, 110, 160))  # bed
    p.box(0.2, 0.2, 2.6, 0.8, 0.9, WHITE)  # kitchen counter
    p.box(5.4, 0.2, 6.0, 1.6, 2.0, WOOD)  # wardrobe (tall)
    p.box(2.8, 2.4, 3.8, 3.2, 0.75, DARK)  # table
    p.box(7.2, 3.4, 7.8, 4.0, 0.8, WHITE)  # washbasin
    return p.scene("studio")


def open_plan() -> Scene:
    """A ~120 m^2 open-plan floor: pillars, kitchen island, lounge, shelving, a meeting room."""
    p = Plan(14.4, 11.2, wall_height=2.8)
    p.room(0.2, 0.2, 14.2, 8.0, wall=(236, 236, 230), floor=(150, 150, 156))  # open floor
    p.room(0.2, 8.15, 6.0, 11.0, wall=(120, 170, 200), floor=(120, 96, 72))  # meeting room
    p.room(6.15, 8.15, 14.2, 11.0, wall=(210, 190, 120), floor=(168, 150, 120))  # kitchen
    p.door(2.4, 8.0, 3.6, 8.15).door(8.0, 8.0, 10.5, 8.15)
    for x in (3.6, 7.2, 10.8):  # pillars (full height)
        for y in (2.7, 5.4):
            p.box(x - 0.2, y - 0.2, x + 0.2, y + 0.2, 2.8, (200, 200, 200))
    p.box(8.6, 9.2, 11.6, 10.0, 0.95, WHITE)  # kitchen island
    p.box(6.15, 10.4, 14.2, 11.0, 0.9, WOOD)  # counter
    p.box(1.2, 9.2, 4.6, 10.2, 0.75, DARK)  # meeting table
    p.box(0.2, 0.2, 0.7, 3.0, 2.0, WOOD).box(0.2, 4.2, 0.7, 7.0, 2.0, WOOD)  # shelves
    # sofa, coffee table
    p.box(12.0, 0.8, 13.8, 1.8, 0.8, BLUE).box(12.6, 2.4, 13.4, 3.2, 0.45, WHITE)
    p.box(4.6, 0.9, 6.2, 1.7, 0.75, GREY).box(8.2, 0.9, 9.8, 1.7, 0.75, GREY)  # desks
    p.box(4.6, 6.2, 6.2, 7.0, 0.75, GREY).box(8.2, 6.2, 9.8, 7.0, 0.75, GREY)
    p.box(13.6, 4.0, 14.2, 7.6, 1.8, RED)  # cabinets
    return p.scene("open-plan")


def _mesh_loft_file(folder: Path) -> Path:
    """A coloured loft built with trimesh: walls, a partition, furniture of every height, a
    rug below the obstacle band and a lamp above it (neither is an obstacle)."""
    import trimesh

    def box(ext, center, rgb):
        b = trimesh.creation.box(extents=ext)
        b.apply_translation(center)
        b.visual.face_colors = list(rgb) + [255]
        return b

    parts = [
        box((9.0, 7.0, 0.1), (4.5, 3.5, -0.05), (168, 140, 110)),  # floor
        box((9.0, 0.15, 2.7), (4.5, 0.075, 1.35), (220, 200, 180)),
        box((9.0, 0.15, 2.7), (4.5, 6.925, 1.35), (220, 200, 180)),
        box((0.15, 7.0, 2.7), (0.075, 3.5, 1.35), (150, 180, 210)),
        box((0.15, 7.0, 2.7), (8.925, 3.5, 1.35), (150, 180, 210)),
        box((0.15, 4.0, 2.7), (5.0, 2.0, 1.35), (200, 120, 110)),  # partition, open at the top end
        box((1.8, 0.9, 0.75), (2.5, 3.5, 0.375), (110, 75, 45)),  # dining table
        box((0.5, 2.4, 2.1), (0.4, 5.4, 1.05), (70, 70, 80)),  # bookshelf
        box((2.2, 0.9, 0.8), (7.0, 5.8, 0.4), (60, 90, 150)),  # sofa
        box((1.0, 0.6, 0.42), (7.0, 4.6, 0.21), (230, 230, 225)),  # coffee table
        box((2.0, 1.6, 0.02), (7.0, 4.6, 0.01), (170, 50, 60)),  # rug (below the band)
        box((0.6, 0.6, 0.3), (2.5, 3.5, 2.2), (250, 240, 200)),  # hanging lamp (above the band)
        box((0.6, 1.6, 1.9), (8.5, 1.2, 0.95), (120, 90, 60)),  # wardrobe
    ]
    column = trimesh.creation.cylinder(radius=0.25, height=2.7, sections=24)
    column.apply_translation((6.5, 2.0, 1.35))
    column.visual.face_colors = [235, 235, 235, 255]
    mesh = trimesh.util.concatenate(parts + [column])
    path = folder / "mesh-loft.glb"
    mesh.export(path)
    return path


def mesh_loft() -> Scene:
    with tempfile.TemporaryDirectory() as tmp:
        scene = import_mesh(_mesh_loft_file(Path(tmp)), "mesh-loft")
    return dataclasses.replace(scene, source="mesh:mesh-loft.glb")  # rendered from its mesh


def _generated(name: str, seed: int, kind: str) -> Callable[[], Scene]:
    def make() -> Scene:
        assert all(seed not in r for r in SPLITS.values()), "bundled seeds stay outside the splits"
        return dataclasses.replace(generate(seed, kind), name=name, source=f"bundled:{kind}:{seed}")

    make.__doc__ = f"Generated {kind}, seed {seed}."
    return make


def lse_arena() -> Scene:
    scene = import_rosmap(CHECKOUT / "tests" / "data" / "lse_arena.yaml", "lse-arena")
    return dataclasses.replace(scene, source="bundled:rosmap:lse_arena.yaml")


RECIPES: dict[str, Callable[[], Scene]] = {
    "cosy-flat": _generated("cosy-flat", 1_000_004, "apartment"),
    "studio": studio,
    "l-flat": _generated("l-flat", 1_000_042, "apartment"),
    "long-office": _generated("long-office", 1_000_005, "office"),
    "open-plan": open_plan,
    "family-house": _generated("family-house", 1_000_005, "apartment"),
    "lse-arena": lse_arena,
    "mesh-loft": mesh_loft,
    "rambling-house": _generated("rambling-house", 1_000_007, "complex"),
}
assert list(RECIPES) == BUNDLED and DEFAULT_SCENE in RECIPES and SMALL_SCENE in RECIPES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=paths.BUNDLED_SCENES_DIR)
    parser.add_argument("names", nargs="*", help="only these (default: all)")
    args = parser.parse_args(argv)
    for name in args.names or BUNDLED:
        scene = RECIPES[name]()
        path = save_scene(scene, args.out / f"{name}.npz")
        w, h = scene.extent_m
        print(f"{name:<14} {scene.explorable_m2:7.1f} m^2  {w:.2f} x {h:.2f} m  "
              f"{path.stat().st_size / 1024:6.1f} KiB  {scene.source}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
