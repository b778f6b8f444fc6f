"""A coloured render mesh built from a scene's grid: floor quads, wall and furniture boxes.

Cells are merged into rectangles of equal height and colour (row runs, then identical runs on
consecutive rows), so that a typical apartment is a few thousand triangles: viser and embree
stay fast. Every face has its own vertices so that flat shading looks right.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np

from lab.scenes.scene import FREE, Scene

_CACHE: "weakref.WeakKeyDictionary[Scene, object]" = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()  # the server builds meshes from several threads


def _rectangles(key: np.ndarray, skip: int) -> np.ndarray:
    """Merge equal-key cells into rectangles.

    Args:
      key: ``[H, W] int64``; cells equal to `skip` are left out.
    Returns:
      ``[R, 5] int64`` rows of (r0, r1, c0, c1, key), half-open.
    """
    h, w = key.shape
    out: list[tuple[int, int, int, int, int]] = []
    open_: dict[tuple[int, int, int], int] = {}  # (c0, c1, key) -> r0
    for r in range(h):
        row = key[r]
        starts = np.flatnonzero(np.concatenate([[True], row[1:] != row[:-1]]))
        ends = np.concatenate([starts[1:], [w]])
        runs = {(int(s), int(e), int(row[s])) for s, e in zip(starts, ends) if row[s] != skip}
        for k in list(open_):
            if k not in runs:
                out.append((open_.pop(k), r, k[0], k[1], k[2]))
        for k in runs:
            open_.setdefault(k, r)
    out.extend((r0, h, k[0], k[1], k[2]) for k, r0 in open_.items())
    return np.asarray(out, np.int64).reshape(-1, 5)


def _quads(corners: np.ndarray, colors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """corners ``[Q, 4, 3]`` counter-clockwise seen from outside -> (vertices, faces, face
    colours)."""
    q = len(corners)
    verts = corners.reshape(-1, 3)
    base = 4 * np.arange(q)[:, None]
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    return verts, faces, np.repeat(colors, 2, axis=0)


def grid_mesh(scene: Scene):
    """Build the render mesh of `scene` from its grid (ignores ``scene.mesh``)."""
    import trimesh

    res = scene.resolution
    ox, oy = scene.origin
    rgb = scene.colors.astype(np.int64)
    rgb_key = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    free = scene.grid == FREE
    h_cm = np.round(scene.heights * 100).astype(np.int64)
    solid_key = np.where(free, -1, (h_cm << 24) | rgb_key)
    floor_key = np.where(free, rgb_key, -1)

    parts_v, parts_f, parts_c = [], [], []
    n_verts = 0

    def add(corners: np.ndarray, colors: np.ndarray) -> None:
        nonlocal n_verts
        if len(corners) == 0:
            return
        v, f, c = _quads(corners, colors)
        parts_v.append(v)
        parts_f.append(f + n_verts)
        parts_c.append(c)
        n_verts += len(v)

    def unpack(rects: np.ndarray):
        x0 = ox + rects[:, 2] * res
        x1 = ox + rects[:, 3] * res
        y0 = oy + rects[:, 0] * res
        y1 = oy + rects[:, 1] * res
        k = rects[:, 4]
        color = np.stack([(k >> 16) & 255, (k >> 8) & 255, k & 255], axis=1).astype(np.uint8)
        return x0, x1, y0, y1, (k >> 24) / 100.0, color

    fl = _rectangles(floor_key, -1)
    if len(fl):
        x0, x1, y0, y1, _, color = unpack(fl)
        z = np.zeros_like(x0)
        add(np.stack([np.stack([x0, y0, z], 1), np.stack([x1, y0, z], 1),
                      np.stack([x1, y1, z], 1), np.stack([x0, y1, z], 1)], 1), color)

    bx = _rectangles(solid_key, -1)
    if len(bx):
        x0, x1, y0, y1, top, color = unpack(bx)
        z0 = np.zeros_like(x0)

        def p(x, y, z):
            return np.stack([x, y, z], 1)

        lit = np.clip(color.astype(np.float32) * 1.08 + 6, 0, 255).astype(np.uint8)
        add(np.stack([p(x0, y0, top), p(x1, y0, top), p(x1, y1, top), p(x0, y1, top)], 1), lit)
        # the sides, in order -y, +y, -x, +x
        add(np.stack([p(x0, y0, z0), p(x1, y0, z0), p(x1, y0, top), p(x0, y0, top)], 1), color)
        add(np.stack([p(x1, y1, z0), p(x0, y1, z0), p(x0, y1, top), p(x1, y1, top)], 1), color)
        add(np.stack([p(x0, y1, z0), p(x0, y0, z0), p(x0, y0, top), p(x0, y1, top)], 1), color)
        add(np.stack([p(x1, y0, z0), p(x1, y1, z0), p(x1, y1, top), p(x1, y0, top)], 1), color)

    verts = np.concatenate(parts_v).astype(np.float64)
    faces = np.concatenate(parts_f).astype(np.int64)
    colors = np.concatenate(parts_c)
    alpha = np.full((len(colors), 1), 255, np.uint8)
    return trimesh.Trimesh(vertices=verts, faces=faces,
                           face_colors=np.concatenate([colors, alpha], 1), process=False)


def scene_mesh(scene: Scene):
    """The scene's render mesh as one ``trimesh.Trimesh`` with face or vertex colours.

    Imported meshes are returned as kept (a ``trimesh.Scene`` is flattened into one mesh);
    grid scenes get a mesh built from the grid. Cached per scene object.
    """
    with _LOCK:
        cached = _CACHE.get(scene)
    if cached is not None:
        return cached
    import trimesh

    if scene.mesh is None:
        mesh = grid_mesh(scene)
    elif isinstance(scene.mesh, trimesh.Scene):
        mesh = (scene.mesh.to_geometry() if hasattr(scene.mesh, "to_geometry")
                else scene.mesh.dump(concatenate=True))
    else:
        mesh = scene.mesh
    with _LOCK:
        return _CACHE.setdefault(scene, mesh)
