"""Top-down preview image of a scene (north up: the highest y is the first image row)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from lab.scenes.scene import FREE, UNKNOWN, Scene


def preview_image(scene: Scene, scale: int = 1) -> np.ndarray:
    """RGB top-down view: scene colours, solid outlines darkened, unreachable floor greyed.

    Args:
      scene: the scene.
      scale: integer upsampling factor (each cell becomes scale x scale pixels).
    Returns:
      ``[H * scale, W * scale, 3] uint8``; image row 0 is the scene's top (largest y).
    """
    img = scene.colors.astype(np.float32)
    free = scene.grid == FREE
    solid = ~free
    edge = solid & ndimage.binary_dilation(free)
    img[edge] *= 0.55
    img[scene.grid == UNKNOWN] = (60, 60, 60)
    # Light height shading so tall and low furniture read differently from above.
    shade = 1.0 - 0.25 * np.clip(scene.heights / max(scene.wall_height, 1e-6), 0, 1)
    img[solid & ~edge] *= shade[solid & ~edge, None]
    dim = free & ~scene.explorable
    img[dim] = 0.45 * img[dim] + 0.55 * 150.0
    out = np.clip(img, 0, 255).astype(np.uint8)[::-1]
    scale = max(1, int(scale))
    if scale > 1:
        out = np.repeat(np.repeat(out, scale, axis=0), scale, axis=1)
    return np.ascontiguousarray(out)
