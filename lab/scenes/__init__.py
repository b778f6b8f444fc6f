"""Scenes: every room the robot can explore (bundled, generated, imported)."""

from lab.scenes.scene import (
    CAMERA_HEIGHT,
    FREE,
    OBSTACLE,
    OBSTACLE_BAND,
    RESOLUTION,
    ROBOT_RADIUS,
    UNKNOWN,
    Scene,
    SceneError,
)

__all__ = [
    "CAMERA_HEIGHT",
    "FREE",
    "OBSTACLE",
    "OBSTACLE_BAND",
    "RESOLUTION",
    "ROBOT_RADIUS",
    "UNKNOWN",
    "Scene",
    "SceneError",
]
