"""ROS map_server maps: a ``.yaml`` naming a ``.pgm``/``.png`` occupancy image."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from lab.scenes.build import MAX_EXTENT_M, check_resolution, finalize_scene, safe_name
from lab.scenes.raster import crop_known, denoise, pad_border, read_image, resample_classes, to_gray
from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, UNKNOWN, Scene, SceneError


def read_map_yaml(path: Path) -> dict:
    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"cannot read {path.name}: {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise SceneError(f"{path.name} is not valid YAML{where}") from None
    if not isinstance(meta, dict) or "image" not in meta:
        raise SceneError(f"{path.name} is not a ROS map yaml (no 'image' key)")
    return meta


def _number(meta: dict, key: str, default: float | None, path: Path) -> float:
    value = meta.get(key, default)
    if value is None:
        raise SceneError(f"{path.name} lacks '{key}'")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise SceneError(f"{path.name}: '{key}' must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise SceneError(f"{path.name}: '{key}' is not finite")
    return out


def occupancy_classes(gray: np.ndarray, negate: bool, occupied_thresh: float, free_thresh: float,
                      mode: str = "trinary") -> np.ndarray:
    """map_server's rule: p = (255 - v) / 255 (or v / 255 if negate); occupied if
    p > occupied_thresh, free if p < free_thresh, else unknown. ``raw`` reads v as 0..100.

    Args:
      gray: ``[H, W]`` grey values 0..255, image row 0 at the top.
    Returns:
      ``[H, W] uint8`` classes, row 0 = lowest y (the image flipped).
    """
    if mode == "raw":
        p = gray / 100.0
        out = np.full(gray.shape, UNKNOWN, np.uint8)
        out[(gray <= 100) & (p > occupied_thresh)] = OBSTACLE
        out[(p < free_thresh)] = FREE
    else:
        p = gray / 255.0 if negate else (255.0 - gray) / 255.0
        out = np.full(gray.shape, UNKNOWN, np.uint8)
        out[p > occupied_thresh] = OBSTACLE
        out[p < free_thresh] = FREE
    return out[::-1].copy()


def import_rosmap(path: Path, name: str | None = None, resolution: float | None = None,
                  max_extent_m: float = MAX_EXTENT_M) -> Scene:
    """Import a map_server map; `resolution` overrides the yaml's.

    The yaml's origin (x, y) is honoured; a non-zero yaw is not applied (the scene frame is
    the image's axes). The map is cropped to its known part, denoised, resampled to 5 cm and
    walled at the border; unknown cells are solid and never explorable.
    """
    meta = read_map_yaml(path)
    res = check_resolution(meta.get("resolution") if resolution is None else resolution)
    negate = bool(int(_number(meta, "negate", 0, path)))
    occ = _number(meta, "occupied_thresh", 0.65, path)
    free = _number(meta, "free_thresh", 0.196, path)
    if not 0.0 <= free <= occ <= 1.0:
        raise SceneError(f"{path.name}: thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, "
                         f"got {free} and {occ}")
    mode = str(meta.get("mode", "trinary")).lower()
    if mode not in ("trinary", "scale", "raw"):
        raise SceneError(f"{path.name}: unknown mode {mode!r} (trinary, scale or raw)")
    origin_raw = meta.get("origin", [0.0, 0.0, 0.0])
    try:
        ox, oy = float(origin_raw[0]), float(origin_raw[1])
    except (TypeError, ValueError, IndexError, KeyError):
        raise SceneError(f"{path.name}: 'origin' must be [x, y, yaw], got {origin_raw!r}") from None
    if not (math.isfinite(ox) and math.isfinite(oy)):
        raise SceneError(f"{path.name}: 'origin' is not finite")
    image = Path(str(meta["image"]))
    image = image if image.is_absolute() else path.parent / image
    if not image.is_file():
        raise SceneError(f"{path.name} names image {image.name}, which does not exist")
    img = read_image(image)
    gray = to_gray(img)
    classes = occupancy_classes(gray, negate, occ, free, mode)
    classes, (ox, oy) = crop_known(classes, (ox, oy), res=res)
    h, w = classes.shape
    if max(h, w) * res > max_extent_m:
        raise SceneError(f"map {path.name} is {w * res:.1f} m x {h * res:.1f} m, larger than the "
                         f"{max_extent_m:g} m limit")
    grid = denoise(resample_classes(classes, res, RESOLUTION))
    grid, origin = pad_border(grid, (ox, oy))
    return finalize_scene(safe_name(name or path.stem), f"rosmap:{path.name}", grid,
                          origin=origin, max_extent_m=max_extent_m + 0.2)
