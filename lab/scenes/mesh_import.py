"""3D meshes (OBJ, GLB/GLTF, PLY, STL) -> occupancy grid, heights and colours.

The floor is the lowest large horizontal surface (an area-weighted histogram of upward faces);
obstacles are the geometry between 0.25 m and 1.5 m above it; a cell's height is the top of
the geometry standing in it (capped at the wall height); cells with floor under them and no
obstacle are free, cells without floor are unknown (solid). The surfaces are sampled on a
regular barycentric lattice finer than half a cell, so that thin vertical walls mark every
cell they pass through and the result is deterministic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from lab.scenes.build import FLOOR_COLOR, MAX_EXTENT_M, UNKNOWN_COLOR, WALL_COLOR, finalize_scene, safe_name
from lab.scenes.raster import pad_border
from lab.scenes.scene import FREE, OBSTACLE, OBSTACLE_BAND, RESOLUTION, UNKNOWN, Scene, SceneError

MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".stl")
MAX_SAMPLES = 30_000_000
_Y_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], np.float64)  # y -> z


def load_mesh(path: Path, y_up: bool = False):
    """Load `path` into one ``trimesh.Trimesh`` with per-face colours (Z-up).

    Returns:
      (mesh, has_colors).
    """
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="scene")
    except Exception as e:  # trimesh/its loaders raise many types on bad files
        msg = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise SceneError(f"cannot read mesh {path.name}: {msg}") from None
    meshes, colored = [], False
    for geom in _geometries(loaded):
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        visual = geom.visual
        kind = getattr(visual, "kind", None)
        if kind == "texture":
            try:
                visual = visual.to_color()
                kind = visual.kind
            except Exception:  # a broken texture: keep the geometry, drop the colour
                kind = None
        if kind in ("face", "vertex"):
            face_colors = np.asarray(visual.face_colors)[:, :3]
            colored = True
        else:
            face_colors = np.full((len(geom.faces), 3), 160, np.uint8)
        m = trimesh.Trimesh(geom.vertices.copy(), geom.faces.copy(), process=False)
        m.visual.face_colors = np.concatenate(
            [face_colors.astype(np.uint8), np.full((len(face_colors), 1), 255, np.uint8)], axis=1)
        meshes.append(m)
    if not meshes:
        raise SceneError(f"mesh {path.name} is empty (no triangles)")
    mesh = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    if not np.all(np.isfinite(mesh.vertices)):
        raise SceneError(f"mesh {path.name} has NaN or infinite vertices")
    if y_up:
        mesh.apply_transform(_Y_UP)
    return mesh, colored


def _geometries(loaded) -> list:
    import trimesh

    if isinstance(loaded, trimesh.Scene):
        try:
            return list(loaded.dump())
        except Exception as e:
            raise SceneError(f"cannot read mesh scene graph: {type(e).__name__}") from None
    return [loaded]


def find_floor(mesh) -> float:
    """z of the lowest horizontal upward surface holding at least 20% of the largest one's area."""
    normals = mesh.face_normals
    area = mesh.area_faces
    up = (normals[:, 2] > 0.95) & (area > 0)
    if not up.any():
        up = (np.abs(normals[:, 2]) > 0.95) & (area > 0)
    if not up.any():
        return float(mesh.vertices[:, 2].min())
    z = mesh.triangles_center[up, 2]
    bins = np.floor((z - z.min()) / 0.02).astype(np.int64)
    hist = np.bincount(bins, weights=area[up])
    big = np.flatnonzero(hist >= 0.2 * hist.max())
    sel = bins == big[0]
    zs, ws = z[sel], area[up][sel]
    order = np.argsort(zs)
    cum = np.cumsum(ws[order])
    return float(zs[order][np.searchsorted(cum, 0.5 * cum[-1])])  # area-weighted median


def sample_surface(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice points on triangles, at most `spacing` apart along every edge.

    Args:
      tris: ``[T, 3, 3]`` triangle corners.
    Returns:
      (points ``[P, 3]``, index of each point's triangle ``[P]``).
    """
    edges = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2).max(axis=1)  # [T]
    n = np.maximum(1, np.ceil(edges / spacing).astype(np.int64))
    total = int(((n + 1) * (n + 2) // 2).sum())
    if total > MAX_SAMPLES:
        raise SceneError(f"mesh is too large to rasterise ({total:,} samples; simplify it)")
    pts, idx = [], []
    for k in np.unique(n):
        sel = np.flatnonzero(n == k)
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        keep = i + j <= k
        a, b = i[keep] / k, j[keep] / k  # [L]
        c = 1.0 - a - b
        t = tris[sel]  # [S, 3, 3]
        p = (a[None, :, None] * t[:, None, 0] + b[None, :, None] * t[:, None, 1]
             + c[None, :, None] * t[:, None, 2])  # [S, L, 3]
        pts.append(p.reshape(-1, 3))
        idx.append(np.repeat(sel, len(a)))
    return np.concatenate(pts), np.concatenate(idx)


def _fill_solids(grid: np.ndarray, heights: np.ndarray, colors: np.ndarray | None,
                 max_hole_m2: float = 2.0) -> None:
    """Fill the inside of closed furniture taller than the band (only its sides cross it).

    Small non-obstacle regions enclosed by obstacle cells become obstacle, with the height
    and colour of the nearest enclosing cell. In place.
    """
    obstacle = grid == OBSTACLE
    holes, n = ndimage.label(~obstacle, structure=ndimage.generate_binary_structure(2, 1))
    if n == 0:
        return
    border = np.unique(np.concatenate([holes[0], holes[-1], holes[:, 0], holes[:, -1]]))
    sizes = np.bincount(holes.ravel())
    small = sizes * RESOLUTION**2 <= max_hole_m2
    small[0] = False
    small[border] = False
    fill = small[holes]
    if not fill.any():
        return
    idx = ndimage.distance_transform_edt(~obstacle, return_distances=False, return_indices=True)
    grid[fill] = OBSTACLE
    heights[fill] = heights[idx[0], idx[1]][fill]
    if colors is not None:
        colors[fill] = colors[idx[0], idx[1]][fill]


def mesh_layers(mesh, colored: bool, wall_height: float | None = None):
    """Rasterise a Z-up mesh whose floor is at z = 0.

    Returns:
      (grid ``[H, W]``, heights ``[H, W]``, colors ``[H, W, 3]`` or None, origin, wall_height).
    """
    res = RESOLUTION
    lo_band, hi_band = OBSTACLE_BAND
    tris = mesh.triangles  # [T, 3, 3]
    zmin, zmax = tris[:, :, 2].min(axis=1), tris[:, :, 2].max(axis=1)
    band = (zmax >= lo_band) & (zmin <= hi_band)
    floorish = (zmin <= 0.05) & (zmax <= 0.1) & (zmin >= -0.1)
    if wall_height is None:
        top = float(zmax[band].max()) if band.any() else 2.5
        wall_height = float(np.clip(top, 2.0, 5.0))
    xy_lo = (np.floor(mesh.bounds[0, :2] / res + 1e-3) - 1) * res  # one spare cell below
    xy_hi = mesh.bounds[1, :2]
    shape = (int(np.ceil((xy_hi[1] - xy_lo[1]) / res)) + 1, int(np.ceil((xy_hi[0] - xy_lo[0]) / res)) + 1)

    eps = 1e-4 / res  # geometry within 0.1 mm of a cell boundary marks both cells (format rounding)

    def cells(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cells of points `p`: (rows, cols, point index), a point near a boundary twice."""
        fy = (p[:, 1] - xy_lo[1]) / res
        fx = (p[:, 0] - xy_lo[0]) / res
        r, c = np.floor(fy).astype(np.int64), np.floor(fx).astype(np.int64)
        idx = np.arange(len(p))
        rs, cs, ids = [r], [c], [idx]
        for shift_r, shift_c, near in (
            (-1, 0, fy - r < eps), (1, 0, fy - r > 1 - eps), (0, -1, fx - c < eps), (0, 1, fx - c > 1 - eps),
        ):
            rs.append(r[near] + shift_r)
            cs.append(c[near] + shift_c)
            ids.append(idx[near])
        r, c, idx = np.concatenate(rs), np.concatenate(cs), np.concatenate(ids)
        return np.clip(r, 0, shape[0] - 1), np.clip(c, 0, shape[1] - 1), idx

    face_rgb = np.asarray(mesh.visual.face_colors)[:, :3] if colored else None
    grid = np.full(shape, UNKNOWN, np.uint8)
    heights = np.zeros(shape, np.float32)
    colors = np.zeros(shape + (3,), np.uint8) if colored else None

    if floorish.any():
        fp, fi = sample_surface(tris[floorish], res / 2)
        order = np.argsort(fp[:, 2], kind="stable")  # a rug over the floor wins the colour
        fp, fi = fp[order], fi[order]
        r, c, k = cells(fp)
        grid[r, c] = FREE
        if colored:
            colors[r, c] = face_rgb[np.flatnonzero(floorish)[fi[k]]]
        # Close pinholes between floor samples of a coarse, tilted or noisy floor.
        filled = ndimage.binary_closing(grid == FREE, structure=np.ones((3, 3), bool), border_value=0)
        grid[filled & (grid == UNKNOWN)] = FREE
    else:  # no floor geometry: everything under the mesh's footprint is floor
        grid[:] = FREE

    if band.any():
        bp, bi = sample_surface(tris[band], res / 2)
        in_band = (bp[:, 2] >= lo_band) & (bp[:, 2] <= hi_band)
        r, c, _ = cells(bp[in_band])
        grid[r, c] = OBSTACLE
        # Heights: the top of any band-crossing geometry in the cell; colours: of the highest
        # sample (what is seen from above). Samples sorted by z, so later writes are higher.
        above = np.flatnonzero(bp[:, 2] >= lo_band)
        above = above[np.argsort(bp[above, 2], kind="stable")]
        ra, ca, k = cells(bp[above])
        z = np.minimum(bp[above[k], 2], wall_height).astype(np.float32)
        np.maximum.at(heights, (ra, ca), z)
        if colored:
            colors[ra, ca] = face_rgb[np.flatnonzero(band)[bi[above[k]]]]
    _fill_solids(grid, heights, colors)
    heights[grid != OBSTACLE] = 0.0
    if colored:
        painted = np.zeros(shape, bool)
        if floorish.any():
            painted[cells(fp)[:2]] = True
        if band.any():
            painted[ra, ca] = True
        defaults = np.select([grid == FREE, grid == OBSTACLE], [0, 1], 2)
        palette = np.array([FLOOR_COLOR, WALL_COLOR, UNKNOWN_COLOR], np.uint8)
        colors[~painted] = palette[defaults[~painted]]
    return grid, heights, colors, (float(xy_lo[0]), float(xy_lo[1])), wall_height


def import_mesh(path: Path, name: str | None = None, y_up: bool = False,
                max_extent_m: float = MAX_EXTENT_M) -> Scene:
    """Import a mesh; the kept render mesh is re-based so that the floor is at z = 0."""
    mesh, colored = load_mesh(path, y_up=y_up)
    ext = mesh.bounds[1] - mesh.bounds[0]
    if max(ext[0], ext[1]) > max_extent_m:
        raise SceneError(f"mesh {path.name} is {ext[0]:.1f} m x {ext[1]:.1f} m, larger than the "
                         f"{max_extent_m:g} m limit (is it in millimetres, or Y-up?)")
    floor = find_floor(mesh)
    mesh.apply_translation([0.0, 0.0, -floor])
    grid, heights, colors, origin, wall_height = mesh_layers(mesh, colored)
    grid, origin = pad_border(grid, origin)
    heights = np.pad(heights, 2, constant_values=wall_height)
    if colors is not None:
        colors = np.pad(colors, ((2, 2), (2, 2), (0, 0)), mode="edge")
    return finalize_scene(safe_name(name or path.stem), f"mesh:{path.name}", grid, heights=heights,
                          colors=colors, origin=origin, wall_height=wall_height, mesh=mesh,
                          max_extent_m=max_extent_m + 0.3)
