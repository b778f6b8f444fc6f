"""The robot's RGB-D camera: 90 deg field of view, 1.25 m high, level, square frames.

Grid-derived scenes are 2.5-D and use the exact heightfield ray caster (`lab.sim.raycast`);
scenes imported from a mesh (``source`` ``"mesh:..."`` with ``scene.mesh`` set) are ray cast
against the original mesh with embree through trimesh, which is exact for any geometry.
"""

from __future__ import annotations

import math

import numpy as np

from lab.scenes.scene import CAMERA_HEIGHT, Scene
from lab.sim.raycast import CEILING_RGB, MAX_DEPTH, raycast_heightfield

FOV_DEG = 90.0
FRAME_SIZES = (128, 256)


def is_mesh_scene(scene: Scene) -> bool:
    return scene.mesh is not None and scene.source.startswith("mesh:")


class Camera:
    """Renders `scene` from robot poses.

    Attributes:
      size: frame side in pixels.
    """

    def __init__(self, scene: Scene, size: int = 128):
        if not isinstance(size, (int, np.integer)) or size < 8 or size % 2:
            raise ValueError(f"frame size must be an even number of pixels >= 8, got {size!r}")
        self.scene = scene
        self.size = int(size)
        self._heights = np.ascontiguousarray(scene.heights, np.float32)
        self._colors = np.ascontiguousarray(scene.colors, np.uint8)
        self._mesh = _MeshRenderer(scene) if is_mesh_scene(scene) else None
        self._depth = np.zeros((self.size, self.size), np.float32)
        self._rgb = np.zeros((self.size, self.size, 3), np.uint8)

    def render(
        self, pose: tuple[float, float, float], rgb: bool = True
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """Render from (x, y, heading).

        Returns:
          (``[S, S, 3] uint8`` or None when ``rgb`` is False, ``[S, S] float32`` z-depth in
          metres, clipped to 10 m). Both are fresh arrays.
        """
        if self._mesh is not None:
            x, y, th = (float(v) for v in pose)
            return self._mesh.render(x, y, th, self.size, rgb)
        self._cast(pose, rgb, 1)
        return (self._rgb.copy() if rgb else None), self._depth.copy()

    def render_depth_columns(self, pose: tuple[float, float, float], step: int) -> np.ndarray:
        """Depth of every `step`-th column only (the others are stale): exactly the pixels a
        mapper that reads every `step`-th pixel uses, at a fraction of the cost.

        Returns:
          ``[S, S] float32``, a view of the camera's buffer (valid until the next render).
        """
        if self._mesh is not None:
            return self.render(pose, rgb=False)[1]
        self._cast(pose, False, step)
        return self._depth

    def _cast(self, pose: tuple[float, float, float], rgb: bool, step: int) -> None:
        """Heightfield ray casting into the camera's own buffers (every `step`-th column)."""
        x, y, th = (float(v) for v in pose)
        s = self.scene
        raycast_heightfield(
            self._heights, self._colors, s.origin[0], s.origin[1], s.resolution,
            x, y, th, CAMERA_HEIGHT, float(s.wall_height), self.size, rgb,
            self._depth, self._rgb, step,
        )


class _MeshRenderer:
    """Embree ray casting against an arbitrary coloured mesh (floor at z = 0)."""

    def __init__(self, scene: Scene):
        import trimesh

        mesh = scene.mesh
        if isinstance(mesh, trimesh.Scene):
            mesh = (
                mesh.to_geometry() if hasattr(mesh, "to_geometry") else mesh.dump(concatenate=True)
            )
        self.mesh = mesh
        try:
            from trimesh.ray.ray_pyembree import RayMeshIntersector

            self.ray = RayMeshIntersector(mesh)
        except Exception:  # embree missing: trimesh's pure-python intersector (slow, exact)
            from trimesh.ray.ray_triangle import RayMeshIntersector as Slow

            self.ray = Slow(mesh)
        colors = _face_colors(mesh)
        if colors is None or len(colors) != len(mesh.faces):
            colors = np.tile(np.array([[200, 200, 200, 255]], np.uint8), (len(mesh.faces), 1))
        self.face_rgb = np.asarray(colors)[:, :3].astype(np.float32)
        self.normals = np.asarray(mesh.face_normals, np.float64)
        self._dirs: dict[int, np.ndarray] = {}

    def _camera_dirs(self, size: int) -> np.ndarray:
        """``[S*S, 3]`` camera-frame (right, up, forward=1) direction per pixel."""
        if size not in self._dirs:
            f = size / 2.0
            c = (np.arange(size) + 0.5 - size / 2.0) / f
            xc, yc = np.meshgrid(c, -c)  # rows go down
            self._dirs[size] = np.stack([xc.ravel(), yc.ravel(), np.ones(size * size)], 1)
        return self._dirs[size]

    def render(self, x: float, y: float, th: float, size: int, want_rgb: bool):
        cam = self._camera_dirs(size)
        fwd = np.array([math.cos(th), math.sin(th), 0.0])
        right = np.array([math.sin(th), -math.cos(th), 0.0])
        upv = np.array([0.0, 0.0, 1.0])
        dirs = cam[:, :1] * right + cam[:, 1:2] * upv + cam[:, 2:3] * fwd  # [S*S, 3]
        origin = np.array([x, y, CAMERA_HEIGHT])
        origins = np.broadcast_to(origin, dirs.shape)
        unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        tri, ray_idx, locs = self.ray.intersects_id(
            origins, unit, multiple_hits=False, return_locations=True
        )
        depth = np.full(size * size, MAX_DEPTH, np.float32)
        z = (locs - origin) @ fwd
        depth[ray_idx] = np.minimum(z, MAX_DEPTH)
        rgb = None
        if want_rgb:
            col = np.tile(np.asarray(CEILING_RGB, np.float32) * 0.5, (size * size, 1))
            lam = np.abs(np.sum(self.normals[tri] * unit[ray_idx], axis=1))
            shade = (0.45 + 0.55 * lam) * (0.55 + 0.45 * np.exp(-z / 6.0))
            col[ray_idx] = self.face_rgb[tri] * shade[:, None]
            rgb = np.clip(col, 0, 255).astype(np.uint8).reshape(size, size, 3)
        return rgb, depth.reshape(size, size)


def _face_colors(mesh) -> np.ndarray | None:
    """``[F, 4]`` uint8 face colours of a trimesh mesh, or None.

    Colour visuals carry them directly; texture visuals must be baked first (`to_color`),
    and plain colour visuals have no `to_color`, so asking it of every mesh rendered
    every imported mesh grey.
    """
    import trimesh

    visual = getattr(mesh, "visual", None)
    try:
        if getattr(visual, "kind", None) == "texture":
            # the baked visual is detached from the mesh: per-vertex colours only
            vc = np.asarray(visual.to_color().vertex_colors)
            return trimesh.visual.color.vertex_to_face_color(vc, mesh.faces)
        return None if visual is None else np.asarray(visual.face_colors)
    except Exception:  # a texture trimesh cannot bake: grey, as for an uncoloured mesh
        return None

