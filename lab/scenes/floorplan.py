"""Floor-plan images (PNG/JPG): dark pixels are walls, the rest is floor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from lab.scenes.build import MAX_EXTENT_M, check_resolution, finalize_scene, safe_name
from lab.scenes.raster import pad_border, read_image, resample_classes, to_gray
from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, UNKNOWN, Scene, SceneError

WALL_THRESHOLD = 128  # grey levels below this are walls


def floorplan_grid(gray: np.ndarray, metres_per_pixel: float) -> np.ndarray:
    """``[H, W]`` grey image (row 0 = top) -> ``[H', W']`` grid at 5 cm, row 0 = bottom.

    Floor connected to the image border is the outside of the building and becomes unknown
    (solid), unless nothing else would be left, in which case the border is walled off.
    """
    walls = gray < WALL_THRESHOLD
    grid = np.where(walls, OBSTACLE, FREE).astype(np.uint8)[::-1]
    grid = resample_classes(grid, metres_per_pixel, RESOLUTION)
    free = grid == FREE
    labels, n = ndimage.label(free, structure=ndimage.generate_binary_structure(2, 1))
    if n:
        border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        outside = np.isin(labels, border[border > 0])
        if (free & ~outside).sum() * RESOLUTION**2 >= 2.0:
            grid[outside] = UNKNOWN
    return grid


def import_floorplan(path: Path, name: str | None = None, resolution: float | None = None,
                     max_extent_m: float = MAX_EXTENT_M) -> Scene:
    """A floor-plan image at `resolution` metres per pixel (default 0.05)."""
    mpp = check_resolution(RESOLUTION if resolution is None else resolution)
    img = read_image(path)
    h, w = img.shape[:2]
    if max(h, w) * mpp > max_extent_m:
        raise SceneError(f"floor plan {path.name} is {w * mpp:.1f} m x {h * mpp:.1f} m at {mpp} m "
                         f"per pixel, larger than the {max_extent_m:g} m limit")
    grid = floorplan_grid(to_gray(img), mpp)
    grid, origin = pad_border(grid, (0.0, 0.0))
    return finalize_scene(safe_name(name or path.stem), f"floorplan:{path.name}", grid,
                          origin=origin, max_extent_m=max_extent_m + 0.2)
