"""The 3D view: scene mesh, robot, frustum, paths, goal grid + heatmap, floor map overlays.

Nodes are created once per scene and then updated by assignment; names are paths so that
a subtree (e.g. ``/maps``) can be hidden at once.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.transforms as vtf

from lab.server import render

Z_MAP, Z_HEAT, Z_GRID, Z_PATH = 0.015, 0.025, 0.03, 0.05
OVERLAYS = ("none", "ground truth", "sensor map", "predicted map", "imagined")


def _camera_wxyz(heading: float) -> np.ndarray:
    """OpenCV camera (x right, y down, z forward) looking level along ``heading``."""
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[s, 0.0, c], [-c, 0.0, s], [0.0, -1.0, 0.0]])  # columns: right, down, forward
    return vtf.SO3.from_matrix(rot).wxyz


class SceneLayer:
    """Owns every scene node of the lab; `update_*` methods only assign."""

    def __init__(self, server: viser.ViserServer, camera_height: float):
        self.server = server
        self.camera_height = camera_height
        self._scene_key: tuple | None = None
        self.frame: tuple[float, float, float] | None = None
        self.goals = 0
        server.scene.set_up_direction("+z")
        sc = server.scene
        self.robot = sc.add_icosphere(
            "/agent/robot", radius=0.15, color=(230, 60, 50), position=(0, 0, 0.15)
        )
        # A marker above the wall tops, so the robot can be found from any viewpoint.
        self.pin = sc.add_icosphere(
            "/agent/pin", radius=0.22, color=(230, 60, 50), position=(0, 0, 3.0)
        )
        self.frustum = sc.add_camera_frustum(
            "/agent/frustum",
            fov=np.pi / 2,
            aspect=1.0,
            scale=0.45,
            color=(230, 60, 50),
            thickness=0.02,
        )
        empty = np.zeros((1, 2, 3), np.float32)
        self.trajectory = sc.add_line_segments(
            "/agent/trajectory", empty, (66, 140, 244), thickness=0.04
        )
        self.path = sc.add_line_segments("/agent/path", empty, (250, 160, 20), thickness=0.05)
        self.goal = sc.add_icosphere(
            "/agent/goal", radius=0.18, color=(250, 160, 20), position=(0, 0, 0.2), visible=False
        )
        self.choice = sc.add_icosphere(
            "/agent/choice",
            radius=0.14,
            color=(150, 60, 220),
            position=(0, 0, 0.2),
            visible=False,
            opacity=0.7,
        )
        self.imagined = sc.add_camera_frustum(
            "/mcts/imagined_pose",
            fov=np.pi / 2,
            aspect=1.0,
            scale=0.35,
            color=(31, 111, 235),
            visible=False,
        )
        self.pin_height = 3.0
        self.mesh = None
        self.grid = None
        self.heatmap = None
        self.overlays: dict[str, viser.ImageHandle] = {}
        self.overlay = "ground truth"

    # -- per scene ---------------------------------------------------------------------------
    def set_scene(
        self, scene_name: str, mesh, frame: tuple[float, float, float], goals: int
    ) -> bool:
        """(Re)build the scene-dependent nodes when the scene or its map frame changed."""
        key = (scene_name, tuple(round(v, 6) for v in frame), goals)
        if key == self._scene_key:
            return False
        self._scene_key = key
        self.frame, self.goals = frame, goals
        self.pin_height = (
            float(getattr(mesh, "bounds", np.array([[0, 0, 0], [0, 0, 2.5]]))[1][2]) + 0.4
        )
        sc = self.server.scene
        x0, y0, side = frame
        center = (x0 + side / 2, y0 + side / 2)
        self.mesh = sc.add_mesh_trimesh("/scene/mesh", mesh)
        self.grid = sc.add_line_segments(
            "/goals/grid",
            render.grid_segments(frame, goals, Z_GRID),
            (120, 120, 130),
            thickness=0.02,
        )
        self.heatmap = sc.add_image(
            "/goals/heatmap",
            render.heatmap_rgba(None, goals),
            render_width=side,
            render_height=side,
            format="png",
            position=(center[0], center[1], Z_HEAT),
            cast_shadow=False,
            receive_shadow=False,
        )
        blank = np.zeros((8, 8, 3), np.uint8)
        for name, node in (
            ("ground truth", "/maps/truth"),
            ("sensor map", "/maps/sensor"),
            ("predicted map", "/maps/predicted"),
            ("imagined", "/maps/imagined"),
        ):
            self.overlays[name] = sc.add_image(
                node,
                blank,
                render_width=side,
                render_height=side,
                format="png",
                position=(center[0], center[1], Z_MAP),
                cast_shadow=False,
                receive_shadow=False,
                visible=name == self.overlay,
            )
        self.server.initial_camera.position = (center[0], center[1] - 0.55 * side, 0.95 * side)
        self.server.initial_camera.look_at = (center[0], center[1], 0.0)
        for client in self.server.get_clients().values():
            client.camera.position = (center[0], center[1] - 0.55 * side, 0.95 * side)
            client.camera.look_at = (center[0], center[1], 0.0)
        return True

    def set_overlay(self, name: str) -> None:
        if name not in OVERLAYS:
            raise ValueError(f"unknown overlay {name!r}")
        self.overlay = name
        for key, handle in self.overlays.items():
            handle.visible = key == name

    # -- per step ----------------------------------------------------------------------------
    def update_agent(self, snap: dict) -> None:
        """Cheap updates: poses, paths, goal markers."""
        x, y, h = snap["pose"]
        self.robot.position = (x, y, 0.15)
        self.pin.position = (x, y, self.pin_height)
        self.frustum.position = (x, y, self.camera_height)
        self.frustum.wxyz = _camera_wxyz(h)
        self.trajectory.points = render.polyline_segments(snap["trajectory"], Z_PATH)
        planned = snap["planned_path"]
        self.path.points = render.polyline_segments(planned, Z_PATH + 0.01)
        self.path.visible = planned.shape[0] >= 2
        if snap["goal_xy"] is not None:
            gx, gy = snap["goal_xy"]
            self.goal.position = (gx, gy, 0.2)
            self.goal.visible = True
        else:
            self.goal.visible = False
        # When the goal was hand-picked, show the agent's own choice beside it.
        agent_action = snap.get("agent_action")
        if snap.get("hand_picked") and agent_action is not None and self.frame is not None:
            self.choice.position = self._cell_center(agent_action) + (0.2,)
            self.choice.visible = True
        else:
            self.choice.visible = False

    def update_images(
        self, snap: dict, truth_img: np.ndarray, sensor_img: np.ndarray, pred_img: np.ndarray | None
    ) -> None:
        """Texture updates (callers throttle these)."""
        self.heatmap.image = render.heatmap_rgba(
            snap["weights"], snap["goals"], snap.get("valid_goals")
        )
        self.overlays["ground truth"].image = truth_img
        self.overlays["sensor map"].image = sensor_img
        if pred_img is not None:
            self.overlays["predicted map"].image = pred_img

    def show_imagined(self, map_img: np.ndarray | None, pose: np.ndarray | None) -> None:
        if map_img is not None:
            self.overlays["imagined"].image = map_img
        if pose is None:
            self.imagined.visible = False
            return
        self.imagined.position = (float(pose[0]), float(pose[1]), self.camera_height)
        self.imagined.wxyz = _camera_wxyz(float(pose[2]))
        self.imagined.visible = True

    def _cell_center(self, cell: int) -> tuple[float, float]:
        x0, y0, side = self.frame
        size = side / self.goals
        row, col = divmod(int(cell), self.goals)
        return (x0 + (col + 0.5) * size, y0 + (row + 0.5) * size)


def ray_floor_hit(origin, direction) -> tuple[float, float] | None:
    """Where a click ray meets the floor z = 0, or None if it points up or along it."""
    o = np.asarray(origin, np.float64)
    d = np.asarray(direction, np.float64)
    if d[2] >= -1e-9:
        return None
    t = -o[2] / d[2]
    if t < 0:
        return None
    p = o + t * d
    return float(p[0]), float(p[1])
