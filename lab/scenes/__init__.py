"""Scenes: every room the robot can explore (bundled, generated, imported)."""

from lab.scenes.build import finalize_scene, safe_name, traversable_mask
from lab.scenes.generate import KINDS, SPLITS, generate, split_scene
from lab.scenes.library import (
    BUNDLED,
    DEFAULT_SCENE,
    SMALL_SCENE,
    import_scene,
    import_scene_bytes,
    list_scenes,
    load_scene,
    scene_summary,
)
from lab.scenes.mesh import scene_mesh
from lab.scenes.preview import preview_image
from lab.scenes.scene import (
    CAMERA_HEIGHT,
    DEFAULT_WALL_HEIGHT,
    FREE,
    OBSTACLE,
    OBSTACLE_BAND,
    RESOLUTION,
    ROBOT_RADIUS,
    UNKNOWN,
    Scene,
    SceneError,
)
from lab.scenes.storage import read_scene, save_scene

__all__ = [
    "BUNDLED",
    "CAMERA_HEIGHT",
    "DEFAULT_SCENE",
    "DEFAULT_WALL_HEIGHT",
    "FREE",
    "KINDS",
    "OBSTACLE",
    "OBSTACLE_BAND",
    "RESOLUTION",
    "ROBOT_RADIUS",
    "SMALL_SCENE",
    "SPLITS",
    "UNKNOWN",
    "Scene",
    "SceneError",
    "finalize_scene",
    "generate",
    "import_scene",
    "import_scene_bytes",
    "list_scenes",
    "load_scene",
    "preview_image",
    "read_scene",
    "safe_name",
    "save_scene",
    "scene_mesh",
    "scene_summary",
    "split_scene",
    "traversable_mask",
]
