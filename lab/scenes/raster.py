"""Raster helpers shared by the image importers: reading, resampling, denoising, padding."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from lab import limits
from lab.scenes.imageinfo import check_image
from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, UNKNOWN, SceneError

MAX_PIXELS = limits.MAX_IMAGE_PIXELS


def read_bounded(path: Path, max_bytes: int = limits.MAX_FILE_BYTES) -> bytes:
    """The bytes of `path`, refusing (SceneError) a file larger than `max_bytes`."""
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise SceneError(f"cannot read {path.name}: {e.strerror or type(e).__name__}") from None
    if len(data) > max_bytes:
        raise SceneError(f"{path.name} is larger than {max_bytes // limits.MIB} MiB")
    return data


def decode_image(data: bytes, name: str) -> np.ndarray:
    """Image bytes -> ``[H, W]`` or ``[H, W, C]`` (8 or 16 bit); the header is sized first."""
    import cv2

    if len(data) == 0:
        raise SceneError(f"image {name} is empty")
    info = check_image(data, name)
    try:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    if img is None or img.size == 0:
        raise SceneError(f"image {name} is unreadable or corrupt")
    if img.shape[:2] != (info.height, info.width):
        raise SceneError(f"image {name} decodes to {img.shape[1]}x{img.shape[0]}, not the "
                         f"{info.width}x{info.height} its header declares")
    return img


def read_image(path: Path) -> np.ndarray:
    """An image file as ``[H, W]`` or ``[H, W, C]`` array (8 or 16 bit), or SceneError."""
    return decode_image(read_bounded(path), path.name)


def to_gray(img: np.ndarray) -> np.ndarray:
    """``[H, W] float32`` in [0, 255]; transparent pixels count as white (nothing drawn).

    Channel by channel, so that a large RGBA image costs a few grey planes, not a float copy.
    """
    scale = 1.0 / 257.0 if img.dtype == np.uint16 else 1.0
    if img.ndim == 2:
        return img.astype(np.float32) * np.float32(scale)
    planes = 3 if img.shape[2] >= 3 else 1
    gray = np.zeros(img.shape[:2], np.float32)
    for k in range(planes):
        gray += img[..., k].astype(np.float32)
    gray /= np.float32(planes)
    if scale != 1.0:
        gray *= np.float32(scale)
    if img.shape[2] == 4:
        alpha = img[..., 3].astype(np.float32) * np.float32(scale / 255.0)
        gray *= alpha
        gray += 255.0 * (1.0 - alpha)
    return gray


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
        frac[cls] = cv2.resize((grid == cls).astype(np.float32), (out_w, out_h),
                               interpolation=cv2.INTER_AREA)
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
        groups, m = ndimage.label(ndimage.binary_dilation(small, structure=box),
                                  structure=np.ones((3, 3), bool))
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
    closed = ndimage.binary_closing(padded, structure=disk)[
        gap_cells + 1:-gap_cells - 1, gap_cells + 1:-gap_cells - 1
    ]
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
    # not nonzero(): no index per cell
    rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
    r0, r1 = max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, grid.shape[0])
    c0, c1 = max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, grid.shape[1])
    return grid[r0:r1, c0:c1], (origin[0] + c0 * res, origin[1] + r0 * res)
