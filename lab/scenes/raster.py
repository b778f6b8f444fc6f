"""Raster helpers shared by the image importers: reading, resampling, denoising, padding."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, UNKNOWN, SceneError

MAX_PIXELS = 40_000_000


def read_image(path: Path) -> np.ndarray:
    """An image file as ``[H, W]`` or ``[H, W, C]`` array (8 or 16 bit), or SceneError."""
    import cv2

    try:
        data = np.fromfile(path, np.uint8)
    except OSError as e:
        raise SceneError(f"cannot read {path.name}: {e.strerror or e}") from None
    if data.size == 0:
        raise SceneError(f"image {path.name} is empty")
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise SceneError(f"image {path.name} is unreadable or corrupt")
    if img.shape[0] * img.shape[1] > MAX_PIXELS:
        raise SceneError(f"image {path.name} has {img.shape[1]}x{img.shape[0]} pixels, more than "
                         f"{MAX_PIXELS:,}")
    return img


def to_gray(img: np.ndarray) -> np.ndarray:
    """``[H, W] float32`` in [0, 255]; transparent pixels count as white (nothing drawn)."""
    arr = img.astype(np.float32)
    if img.dtype == np.uint16:
        arr = arr / 257.0
    if arr.ndim == 2:
        return arr
    if arr.shape[2] == 4:
        alpha = arr[..., 3:4] / 255.0
        arr = arr[..., :3] * alpha + 255.0 * (1 - alpha)
    return arr[..., :3].mean(axis=2) if arr.shape[2] >= 3 else arr[..., 0]


def resample_classes(grid: np.ndarray, src_res: float, dst_res: float = RESOLUTION) -> np.ndarray:
    """Resample a FREE/OBSTACLE/UNKNOWN grid from `src_res` to `dst_res` metres per cell.

    Downsampling keeps thin walls: a target cell is an obstacle when more than 10% of it is
    obstacle, else free when at least half of it is free, else unknown. Upsampling is nearest.
    """
    import cv2

    if abs(src_res - dst_res) < 1e-9:
        return grid.astype(np.uint8)
    h, w = grid.shape
    out_h = max(1, int(round(h * src_res / dst_res)))
    out_w = max(1, int(round(w * src_res / dst_res)))
    if out_h * out_w > MAX_PIXELS:
        raise SceneError(f"map would be {out_w}x{out_h} cells at {dst_res} m, too large")
    if src_res > dst_res:
        return cv2.resize(grid.astype(np.uint8), (out_w, out_h), interpolation=cv2.INTER_NEAREST)
    frac = {}
    for cls in (FREE, OBSTACLE):
        frac[cls] = cv2.resize((grid == cls).astype(np.float32), (out_w, out_h), interpolation=cv2.INTER_AREA)
    out = np.full((out_h, out_w), UNKNOWN, np.uint8)
    out[frac[FREE] >= 0.5] = FREE
    out[frac[OBSTACLE] > 0.1] = OBSTACLE
    return out


def denoise(grid: np.ndarray, speckle_cells: int = 6, gap_cells: int = 2) -> np.ndarray:
    """Clean a SLAM-built map so that it imports into a sensible scene.

    - speckle: groups of at most `speckle_cells` obstacle cells (cells within 0.1 m of each
      other form a group) surrounded by free space become free; a dotted wall keeps its dots,
      which form one large group;
    - gaps: the solid mask (obstacle or unknown) is closed with a disk of radius `gap_cells`,
      so broken walls and thin laser streaks through windows (gaps up to about
      2 * gap_cells cells, too narrow for the robot anyway) become walls;
    - free pockets too small for anything (<= 4 cells) inside solid become unknown.

    Args:
      grid: ``[H, W]`` FREE / OBSTACLE / UNKNOWN.
    Returns:
      ``[H, W] uint8``, a new array.
    """
    g = grid.astype(np.uint8).copy()
    obstacle = g == OBSTACLE
    # Blobs larger than `speckle_cells` are walls; small blobs within 0.1 m of a wall may be
    # pieces of it and stay. The other small blobs, grouped when within 0.1 m of each other,
    # are speckle if a group has at most `speckle_cells` cells and only free space around it.
    blobs, n = ndimage.label(obstacle, structure=np.ones((3, 3), bool))
    if n:
        sizes = np.bincount(blobs.ravel())
        small = (sizes <= speckle_cells)[blobs] & obstacle
        box = np.ones((5, 5), bool)
        by_wall = ndimage.binary_dilation(obstacle & ~small, structure=box)
        groups, m = ndimage.label(ndimage.binary_dilation(small, structure=box), structure=np.ones((3, 3), bool))
        count = np.bincount(groups[small], minlength=m + 1)
        blocked = np.bincount(groups[(g == UNKNOWN) | (small & by_wall)], minlength=m + 1) > 0
        speckle = (count <= speckle_cells) & ~blocked
        speckle[0] = False
        g[small & speckle[groups]] = FREE
    solid = g != FREE
    yy, xx = np.mgrid[-gap_cells:gap_cells + 1, -gap_cells:gap_cells + 1]
    disk = xx**2 + yy**2 <= gap_cells**2
    # Pad so that closing does not erode at the map border.
    padded = np.pad(solid, gap_cells + 1, constant_values=False)
    closed = ndimage.binary_closing(padded, structure=disk)[gap_cells + 1:-gap_cells - 1, gap_cells + 1:-gap_cells - 1]
    g[closed & ~solid] = OBSTACLE
    free = g == FREE
    labels, n = ndimage.label(free, structure=ndimage.generate_binary_structure(2, 1))
    if n:
        sizes = np.bincount(labels.ravel())
        tiny = sizes <= 4
        tiny[0] = False
        g[tiny[labels]] = UNKNOWN
    return g


def pad_border(grid: np.ndarray, origin: tuple[float, float], cells: int = 2,
               res: float = RESOLUTION) -> tuple[np.ndarray, tuple[float, float]]:
    """Surround the grid with `cells` of wall: free space running into the border is closed."""
    out = np.pad(grid.astype(np.uint8), cells, constant_values=OBSTACLE)
    return out, (origin[0] - cells * res, origin[1] - cells * res)


def crop_known(grid: np.ndarray, origin: tuple[float, float], margin: int = 3,
               res: float = RESOLUTION) -> tuple[np.ndarray, tuple[float, float]]:
    """Crop to the bounding box of the known (free or obstacle) cells plus a margin."""
    known = grid != UNKNOWN
    if not known.any():
        raise SceneError("map has no known cells (everything is unknown)")
    rows, cols = np.nonzero(known)
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin + 1, grid.shape[0])
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, grid.shape[1])
    return grid[r0:r1, c0:c1], (origin[0] + c0 * res, origin[1] + r0 * res)
