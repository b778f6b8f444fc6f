"""ROS map_server maps: a ``.yaml`` naming a ``.pgm``/``.png`` occupancy image."""

from __future__ import annotations

import math
import posixpath
from pathlib import Path, PurePosixPath

import numpy as np

from lab import limits
from lab.scenes.build import MAX_EXTENT_M, check_resolution, finalize_scene, safe_name
from lab.scenes.raster import (
    crop_known,
    denoise,
    pad_border,
    read_bounded,
    read_image,
    resample_classes,
    to_gray,
)
from lab.scenes.safeyaml import load_yaml, short
from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, UNKNOWN, Scene, SceneError


def read_map_yaml(path: Path) -> dict:
    meta = load_yaml(read_bounded(path, limits.MAX_YAML_BYTES), path.name)
    if not isinstance(meta, dict) or "image" not in meta:
        raise SceneError(f"{path.name} is not a ROS map yaml (no 'image' key)")
    return meta


def image_reference(meta: dict, name: str) -> PurePosixPath:
    """The relative image path a map yaml names, or SceneError if it is not one.

    Uploads reference only their own contents: an absolute path, a drive, ``..`` or a URL
    would make the lab read a file of the server's.
    """
    raw = meta.get("image")
    if not isinstance(raw, str) or not raw.strip():
        raise SceneError(f"{name}: 'image' must be a file name, got {short(raw)}")
    text = raw.strip().replace("\\", "/")
    ref = PurePosixPath(posixpath.normpath(text))
    if (ref.is_absolute() or ":" in text or "\x00" in text or ".." in ref.parts
            or text.startswith("~")):
        raise SceneError(f"{name} names its image {short(raw)} outside its own folder; "
                         f"the image must sit beside the yaml (e.g. 'map.pgm')")
    return ref


def map_image_name(data: bytes, name: str) -> str:
    """The relative image path named by a map yaml's bytes (for two-file uploads).

    Raises SceneError for a yaml that is unreadable, refused (aliases, depth, size) or that
    names its image outside its folder.
    """
    meta = load_yaml(data, name)
    if not isinstance(meta, dict) or "image" not in meta:
        raise SceneError(f"{name} is not a ROS map yaml (no 'image' key)")
    return str(image_reference(meta, name))


def _number(meta: dict, key: str, default: float | None, path: Path) -> float:
    value = meta.get(key, default)
    if value is None:
        raise SceneError(f"{path.name} lacks '{key}'")
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise SceneError(f"{path.name}: '{key}' must be a number, got {short(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise SceneError(f"{path.name}: '{key}' must be a number, got {short(value)}") from None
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
                  max_extent_m: float = MAX_EXTENT_M, confine: bool = False) -> Scene:
    """Import a map_server map; `resolution` overrides the yaml's.

    The yaml's origin (x, y) is honoured; a non-zero yaw is not applied (the scene frame is
    the image's axes). The map is cropped to its known part, denoised, resampled to 5 cm and
    walled at the border; unknown cells are solid and never explorable. With `confine`
    (uploads), the image must be a relative path inside the yaml's folder.
    """
    meta = read_map_yaml(path)
    res = check_resolution(meta.get("resolution") if resolution is None else resolution)
    negate = bool(int(_number(meta, "negate", 0, path)))
    occ = _number(meta, "occupied_thresh", 0.65, path)
    free = _number(meta, "free_thresh", 0.196, path)
    if not 0.0 <= free <= occ <= 1.0:
        raise SceneError(f"{path.name}: thresholds must satisfy "
                         f"0 <= free_thresh <= occupied_thresh <= 1, got {free} and {occ}")
    mode = meta.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in ("trinary", "scale", "raw"):
        raise SceneError(f"{path.name}: unknown mode {short(mode)} (trinary, scale or raw)")
    mode = mode.lower()
    origin_raw = meta.get("origin", [0.0, 0.0, 0.0])
    if not isinstance(origin_raw, (list, tuple)) or not 2 <= len(origin_raw) <= 3:
        raise SceneError(f"{path.name}: 'origin' must be [x, y, yaw], got {short(origin_raw)}")
    ox, oy = (_number({"origin": v}, "origin", None, path) for v in origin_raw[:2])
    if confine:
        ref = image_reference(meta, path.name)
        image = path.parent.joinpath(*ref.parts)
        try:
            inside = image.resolve().is_relative_to(path.parent.resolve())
        except (OSError, RuntimeError):
            inside = False
        if not inside:
            raise SceneError(
                f"{path.name} names its image {short(meta['image'])} outside its own folder"
            )
    else:
        raw = meta["image"]
        if not isinstance(raw, str) or not raw.strip() or "\x00" in raw:
            raise SceneError(f"{path.name}: 'image' must be a file name, got {short(raw)}")
        image = Path(raw.strip()).expanduser()
        image = image if image.is_absolute() else path.parent / image
    try:
        found = image.is_file()
    except (OSError, ValueError):
        found = False
    if not found:
        raise SceneError(f"{path.name} names image {short(image.name)}, which does not exist")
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
