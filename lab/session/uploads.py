"""Pairing a ROS map uploaded as two files (its YAML, then its image) into one zip import.

Only data is read: the YAML with `yaml.safe_load`, the image not at all (the scenes
importer parses both later).
"""

from __future__ import annotations

import io
import posixpath
import zipfile

import yaml

from lab.session.errors import SessionError

YAML_SUFFIXES = (".yaml", ".yml")


def is_yaml(filename: str) -> bool:
    return filename.lower().endswith(YAML_SUFFIXES)


def ros_map_image(filename: str, data: bytes) -> str:
    """The image path a ROS map_server YAML names (relative, inside its folder)."""
    try:
        meta = yaml.safe_load(data.decode("utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as e:
        raise SessionError(f"{filename!r} is not a readable YAML file: {e}") from None
    if (
        not isinstance(meta, dict)
        or not isinstance(meta.get("image"), str)
        or not meta["image"].strip()
    ):
        raise SessionError(f"{filename!r} is not a ROS map YAML (it names no 'image')")
    image = posixpath.normpath(meta["image"].strip().replace("\\", "/"))
    if image.startswith(("/", "..")) or ":" in image:
        raise SessionError(f"{filename!r} names its image {meta['image']!r} outside its folder")
    return image


def zip_ros_map(yaml_name: str, yaml_data: bytes, image_path: str, image_data: bytes) -> bytes:
    """A zip holding the YAML and its image where the YAML expects it."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(yaml_name, yaml_data)
        zf.writestr(image_path, image_data)
    return buf.getvalue()
