"""The 3D view: scene mesh, robot, frustum, paths, goal grid + heatmap, floor map overlays.

Nodes are created once per scene and then updated by assignment; names are paths so that
a subtree (e.g. ``/maps``) can be hidden at once.

Registration: the 2-D panels draw the map frame top-is-up (image row 0 = highest y), but
viser lays an image node's row 0 at its *lowest* local y (its plane is turned by pi about x,
OpenCV's y-down convention). `floor_texture` reverses the rows, so that every floor overlay
lies under the walls it maps; `floor_pixel_xy` says where a texture pixel lands.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.transforms as vtf

from lab.server import render

Z_MAP, Z_HEAT, Z_GRID, Z_PATH = 0.015, 0.025, 0.03, 0.05
OVERLAYS = ("none", "ground truth", "sensor map", "predicted map", "imagined")
UP = (0.0, 0.0, 1.0)


def floor_placement(
    frame: tuple[float, float, float], z: float
) -> tuple[tuple[float, float, float], float, float]:
    """Where an image of the map frame ``(x0, y0, side)`` lies on the floor:
    ``(centre position, render width, render height)`` of its (unrotated) image node."""
    x0, y0, side = frame
    return (x0 + side / 2, y0 + side / 2, z), side, side


def floor_texture(image: np.ndarray) -> np.ndarray:
    """A top-is-up image of the map frame ``[N, N, C]`` (a 2-D panel's) -> the texture that
    lies registered on the floor ``[N, N, C]``: row 0 becomes the lowest y, as viser draws it."""
    return np.ascontiguousarray(image[::-1])


def floor_pixel_xy(
    frame: tuple[float, float, float], shape: tuple[int, ...], row: float, col: float
) -> tuple[float, float]:
    """World ``(x, y)`` of the centre of pixel ``(row, col)`` of a floor texture of ``shape``
    ``(H, W, ...)`` placed by `floor_placement`: viser spans the plane's width with the
    columns (+x) and its height with the rows, row 0 at the lowest y."""
    (cx, cy, _), width, height = floor_placement(frame, 0.0)
    h, w = shape[:2]
    return cx - width / 2 + (col + 0.5) * width / w, cy - height / 2 + (row + 0.5) * height / h


def overview_camera(
    frame: tuple[float, float, float], distance: float = 1.0
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """The one camera convention of the live page, the replay and the exported file:
    ``(position, look_at, up)``, from the frame's low-y side (south), above it, looking
    north and down at its centre with +z up, so +x runs left to right on the screen.
    ``distance`` scales how far back it stands (1: the page's view of a room)."""
    x0, y0, side = frame
    cx, cy = x0 + side / 2, y0 + side / 2
    back = distance * side
    return (cx, cy - 0.55 * back, 0.95 * back), (cx, cy, 0.0), UP


def set_camera(
    server: viser.ViserServer, frame: tuple[float, float, float], distance: float = 1.0
) -> None:
    """Point the initial camera ("Reset view") and every connected client's at `frame`."""
    position, look_at, up = overview_camera(frame, distance)
    server.initial_camera.up = up
    server.initial_camera.position = position
    server.initial_camera.look_at = look_at
    for client in server.get_clients().values():
        client.camera.up_direction = up
        client.camera.position = position
        client.camera.look_at = look_at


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
            "/agent/robot", radius=0.15, color=render.ROBOT_RGB, position=(0, 0, 0.15)
        )
        # A marker above the wall tops, so the robot can be found from any viewpoint.
        self.pin = sc.add_icosphere(
            "/agent/pin", radius=0.22, color=render.ROBOT_RGB, position=(0, 0, 3.0)
        )
        self.frustum = sc.add_camera_frustum(
            "/agent/frustum",
            fov=np.pi / 2,
            aspect=1.0,
            scale=0.45,
            color=render.ROBOT_RGB,
            thickness=0.02,
        )
        empty = np.zeros((1, 2, 3), np.float32)
        self.trajectory = sc.add_line_segments(
            "/agent/trajectory", empty, render.VISITED_RGB, thickness=0.04
        )
        self.path = sc.add_line_segments("/agent/path", empty, render.PATH_RGB, thickness=0.05)
        self.goal = sc.add_icosphere(
            "/agent/goal", radius=0.18, color=render.PATH_RGB, position=(0, 0, 0.2), visible=False
        )
        self.choice = sc.add_icosphere(
            "/agent/choice",
            radius=0.14,
            color=render.CHOICE_RGB,
            position=(0, 0, 0.2),
            visible=False,
            opacity=0.7,
        )
        self.imagined = sc.add_camera_frustum(
            "/mcts/imagined_pose",
            fov=np.pi / 2,
            aspect=1.0,
            scale=0.35,
            color=render.PREDICTED_POSE_RGB,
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
        heat_at, side, _ = floor_placement(frame, Z_HEAT)
        map_at = floor_placement(frame, Z_MAP)[0]
        self.mesh = sc.add_mesh_trimesh("/scene/mesh", mesh)
        self.grid = sc.add_line_segments(
            "/goals/grid",
            render.grid_segments(frame, goals, Z_GRID),
            render.GRID_RGB,
            thickness=0.02,
        )
        self.heatmap = sc.add_image(
            "/goals/heatmap",
            floor_texture(render.heatmap_rgba(None, goals)),
            render_width=side,
            render_height=side,
            format="png",
            position=heat_at,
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
                position=map_at,
                cast_shadow=False,
                receive_shadow=False,
                visible=name == self.overlay,
            )
        set_camera(self.server, frame)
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
        self.heatmap.image = floor_texture(
            render.heatmap_rgba(snap["weights"], snap["goals"], snap.get("valid_goals"))
        )
        self.set_overlay_image("ground truth", truth_img)
        self.set_overlay_image("sensor map", sensor_img)
        if pred_img is not None:
            self.set_overlay_image("predicted map", pred_img)

    def set_overlay_image(self, name: str, image: np.ndarray) -> None:
        """Show a top-is-up image of the map frame (a 2-D panel's) as the floor overlay
        ``name``, registered to the scene."""
        self.overlays[name].image = floor_texture(image)

    def show_imagined(self, map_img: np.ndarray | None, pose: np.ndarray | None) -> None:
        if map_img is not None:
            self.set_overlay_image("imagined", map_img)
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
