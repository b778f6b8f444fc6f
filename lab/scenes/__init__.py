"""Scenes: every room the robot can explore (bundled, generated, imported).

    scene = load_scene(DEFAULT_SCENE)          # bundled name, user name, "train-17", or a file
    scene = split_scene("train", 17)           # the 17th training scene (generate(seed) inside)
    scene = import_scene("plan.png", name="home")   # floor plan / ROS yaml / mesh / zip -> LAB_HOME
    mesh = scene_mesh(scene)                   # coloured trimesh (kept mesh or built from grid)

Every scene passes `finalize_scene`: 5 cm grid of FREE/OBSTACLE/UNKNOWN with a solid outer
ring, unknown cells solid (full wall height) and never explorable, `explorable` = free cells a
0.1 m-radius robot can reach from the start poses (>= 2 m^2). Regenerate the bundled files with
``python -m lab.scenes.bundle``.
"""

from lab.scenes.build import finalize_scene, safe_name, traversable_mask
from lab.scenes.generator import KINDS, SPLITS, generate, split_scene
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
