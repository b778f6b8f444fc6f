"""3D meshes (OBJ, GLB/GLTF, PLY, STL) -> occupancy grid, heights and colours.

The floor is the lowest large horizontal surface (an area-weighted histogram of upward faces);
obstacles are the geometry between 0.25 m and 1.5 m above it; a cell's height is the top of
the geometry standing in it (capped at the wall height); cells with floor under them and no
obstacle are free, cells without floor are unknown (solid). The surfaces are sampled on a
regular lattice (`lattice_chunks`) finer than half a cell, so that thin vertical walls mark every
cell they pass through and the result is deterministic.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from lab import limits
from lab.scenes.build import (
    FLOOR_COLOR,
    MAX_EXTENT_M,
    UNKNOWN_COLOR,
    WALL_COLOR,
    finalize_scene,
    safe_name,
)
from lab.scenes.meshcheck import SafeResolver, check_mesh_bytes
from lab.scenes.raster import pad_border, read_bounded
from lab.scenes.scene import FREE, OBSTACLE, OBSTACLE_BAND, RESOLUTION, UNKNOWN, Scene, SceneError

MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".stl")
MAX_SAMPLES = limits.MAX_MESH_SAMPLES
# Lattice step: every point of a surface lies within this of a sample (about what the
# earlier uniform lattice at RESOLUTION / 2 gave on long floor triangles).
SAMPLE_SPACING = RESOLUTION / (2 * np.sqrt(2))

if TYPE_CHECKING:
    import trimesh
_Y_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], np.float64)  # y -> z


def _part_colors(geom) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(vertex RGB ``[V, 3]`` or None, face RGB ``[F, 3]`` or None) of one loaded geometry.

    Vertex and face colours become face colours (flat shading, as before). Textures are
    baked into vertex colours by sampling the image at each vertex's UV (what trimesh's
    `to_color` computes; its face colours are unusable: that visual has no mesh attached).
    """
    visual = geom.visual
    kind = getattr(visual, "kind", None)
    try:
        if kind == "texture":
            vc = np.asarray(visual.to_color().vertex_colors)
            if vc.ndim == 2 and len(vc) == len(geom.vertices) and vc.shape[1] >= 3:
                return vc[:, :3].astype(np.uint8), None
            main = np.asarray(getattr(visual.material, "main_color", None))
            if main.shape == (4,):
                return None, np.tile(main[:3].astype(np.uint8), (len(geom.faces), 1))
            return None, None
        if kind in ("vertex", "face"):  # flat per face, as exported meshes usually are
            return None, np.asarray(visual.face_colors)[:, :3].astype(np.uint8)
    except Exception:  # a broken texture or material: keep the geometry, drop the colour
        return None, None
    return None, None


def _read_mesh(path: Path, root: Path | None):
    """Load `path` with trimesh once its counts (and textures) passed the limits."""
    import trimesh

    suffix = path.suffix.lower()
    data = read_bounded(path)
    resolver = SafeResolver(path.parent if root is None else root)
    check_mesh_bytes(data, suffix, path.name, resolver)
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=suffix[1:], resolver=resolver,
                              force="scene")
        geoms = _geometries(loaded)
    except SceneError:
        raise
    except Exception as e:  # trimesh/its loaders raise many types on bad files
        msg = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise SceneError(f"cannot read mesh {path.name}: {msg}") from None
    if resolver.refused:
        raise SceneError(f"mesh {path.name} is refused: {resolver.refused}")
    return geoms


def load_mesh(path: Path, y_up: bool = False, root: Path | None = None):
    """Load `path` into one ``trimesh.Trimesh`` with its colours (Z-up).

    Face and vertex counts, texture sizes and every referenced file are checked before
    trimesh reads anything; materials and textures are read from `root` (default: the
    file's folder) only. Textured parts keep per-vertex colours baked from the texture
    (other parts are then unmerged so that their faces keep their colours), so that the 3D
    view shows them; otherwise the mesh has face colours.

    Returns:
      (mesh, has_colors).
    """
    import trimesh

    parts, total = [], 0
    for geom in _read_mesh(path, root):
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        faces, verts = np.asarray(geom.faces), np.asarray(geom.vertices)
        if verts.ndim != 2 or verts.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise SceneError(f"mesh {path.name} has vertices or faces of shape {verts.shape} / "
                             f"{faces.shape}")
        if faces.min() < 0 or faces.max() >= len(geom.vertices):
            raise SceneError(f"mesh {path.name} has faces referencing missing vertices")
        total += len(faces)
        if total > limits.MAX_MESH_FACES:
            raise SceneError(f"mesh {path.name} has more than {limits.MAX_MESH_FACES:,} triangles")
        vc, fc = _part_colors(geom)
        parts.append((np.asarray(geom.vertices, np.float64), faces, vc, fc))
    if not parts:
        raise SceneError(f"mesh {path.name} is empty (no triangles)")
    colored = any(vc is not None or fc is not None for _, _, vc, fc in parts)
    if any(vc is not None for _, _, vc, _ in parts):
        mesh = _vertex_colored(parts)
    else:
        meshes = []
        for verts, faces, _, fc in parts:
            fc = np.full((len(faces), 3), 160, np.uint8) if fc is None else fc
            m = trimesh.Trimesh(verts.copy(), faces.copy(), process=False)
            m.visual.face_colors = np.concatenate([fc, np.full((len(fc), 1), 255, np.uint8)],
                                                  axis=1)
            meshes.append(m)
        mesh = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    if not np.all(np.isfinite(mesh.vertices)):
        raise SceneError(f"mesh {path.name} has NaN or infinite vertices")
    if y_up:
        mesh.apply_transform(_Y_UP)
    return mesh, colored


def _vertex_colored(parts: list) -> trimesh.Trimesh:
    """One mesh with per-vertex RGBA from parts of (vertices, faces, vertex RGB, face RGB)."""
    import trimesh

    vs, fs, cs, base = [], [], [], 0
    for verts, faces, vc, fc in parts:
        if vc is None:  # give every face its own corners, coloured like the face
            verts, faces = verts[faces].reshape(-1, 3), np.arange(3 * len(faces)).reshape(-1, 3)
            vc = np.repeat(np.full((len(faces), 3), 160, np.uint8) if fc is None else fc, 3, axis=0)
        vs.append(verts)
        fs.append(faces + base)
        cs.append(vc)
        base += len(verts)
    mesh = trimesh.Trimesh(np.concatenate(vs), np.concatenate(fs), process=False)
    rgb = np.concatenate(cs)
    mesh.visual.vertex_colors = np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], axis=1)
    return mesh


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


def _corner_edges(tris: np.ndarray, spacing: float):
    """Per triangle: the corner opposite its longest edge, its two edges, their lattice counts
    (float, so that a far vertex cannot overflow) and the lattice's point count."""
    lengths = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2)  # [T, 3]: edge k ends at k
    # corner k+1 is opposite edge (k, k+1)? no: see below
    apex = (np.argmax(lengths, axis=1) + 1) % 3
    # edge k joins corners k-1 and k, so the corner opposite edge k is k+1 (mod 3)
    t = np.arange(len(tris))
    v0 = tris[t, apex]
    e1, e2 = tris[t, (apex + 1) % 3] - v0, tris[t, (apex + 2) % 3] - v0
    n1 = np.maximum(1.0, np.ceil(np.linalg.norm(e1, axis=1) / spacing))
    n2 = np.maximum(1.0, np.ceil(np.linalg.norm(e2, axis=1) / spacing))
    return v0, e1, e2, n1, n2


def lattice_counts(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, float]:
    """(points per triangle ``[T]`` as float, total): an upper bound, in float arithmetic so
    that a vertex at 1e12 m cannot overflow past the limit."""
    *_, n1, n2 = _corner_edges(tris, spacing)
    counts = (n1 + 1) * (n2 + 2) / 2 + n1
    return counts, float(counts.sum())


def floor_cost(tris: np.ndarray, res: float = RESOLUTION) -> float:
    """What `floor_cells` visits: bounding-box cells plus edge samples (float: no overflow)."""
    ext = tris[:, :, :2].max(axis=1) - tris[:, :, :2].min(axis=1)
    boxes = (np.floor(ext[:, 0] / res) + 2) * (np.floor(ext[:, 1] / res) + 2)
    edges = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2).sum(axis=1) / SAMPLE_SPACING + 3
    return float((boxes + edges).sum())


def check_samples(total: float) -> None:
    if not total <= MAX_SAMPLES:  # also catches NaN
        raise SceneError(f"mesh is too large to rasterise ({total:,.0f} surface samples, more "
                         f"than {MAX_SAMPLES:,}; simplify it or check its units)")


def lattice_chunks(tris: np.ndarray, spacing: float, max_points: int = limits.MESH_SAMPLE_CHUNK):
    """Lattice points on triangles, in pieces of at most about `max_points`.

    Each triangle is sampled from the corner opposite its longest edge, at
    ``v0 + (i / n1) e1 + (j / n2) e2`` with ``i / n1 + j / n2 <= 1`` and both steps at most
    `spacing` long, so every point of the triangle is within `spacing` of a sample, and a
    long thin wall costs its area, not its length squared. A triangle with more points than
    `max_points` is split by lattice rows.

    Args:
      tris: ``[T, 3, 3]`` triangle corners.
    Yields:
      (points ``[P, 3]``, index of each point's triangle ``[P]``), in triangle then row order.
    """
    v0, e1, e2, n1f, n2f = _corner_edges(tris, spacing)
    check_samples(float(((n1f + 1) * (n2f + 2) / 2 + n1f).sum()))
    n1, n2 = n1f.astype(np.int64), n2f.astype(np.int64)
    rows = n1 + 1  # rows i = 0..n1 of each triangle
    # a first pass over rows only, to split work into pieces of about max_points
    row_tri = np.repeat(np.arange(len(tris)), rows)
    row_i = np.arange(len(row_tri)) - np.repeat(np.cumsum(rows) - rows, rows)
    row_len = (n2[row_tri] * (n1[row_tri] - row_i)) // n1[row_tri] + 1  # j = 0..m-1
    ends = np.cumsum(row_len)
    start = 0
    while start < len(row_tri):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + max_points, side="right")), start + 1)
        tri, i, m = row_tri[start:stop], row_i[start:stop], row_len[start:stop]
        pt_row = np.repeat(np.arange(len(m)), m)
        j = np.arange(len(pt_row)) - np.repeat(np.cumsum(m) - m, m)
        t = tri[pt_row]
        a = (i[pt_row] / n1[t])[:, None]
        b = (j / n2[t])[:, None]
        yield v0[t] + a * e1[t] + b * e2[t], t
        start = stop


def sample_surface(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Every lattice point of `lattice_chunks` at once: (points ``[P, 3]``, triangle ``[P]``)."""
    pieces = list(lattice_chunks(tris, spacing))
    return np.concatenate([p for p, _ in pieces]), np.concatenate([i for _, i in pieces])


def _batches(tris: np.ndarray, spacing: float, size: int = limits.MESH_SAMPLE_CHUNK):
    """`lattice_chunks` regrouped into batches of about `size` points (one batch if it fits,
    which gives exactly the single-pass result)."""
    buf, count = [], 0
    for piece in lattice_chunks(tris, spacing, size):
        buf.append(piece)
        count += len(piece[1])
        if count >= size:
            yield np.concatenate([p for p, _ in buf]), np.concatenate([i for _, i in buf])
            buf, count = [], 0
    if buf:
        yield np.concatenate([p for p, _ in buf]), np.concatenate([i for _, i in buf])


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


def floor_cells(tris: np.ndarray, xy_lo: np.ndarray, shape: tuple[int, int],
                res: float = RESOLUTION, max_pairs: int = limits.MESH_SAMPLE_CHUNK):
    """Cells touched by the xy projection of (nearly horizontal) triangles, in pieces.

    A cell is touched when its centre lies inside the triangle or an edge sample (every
    `SAMPLE_SPACING`) falls in it: the cost is the triangles' bounding boxes in cells, not a
    lattice of several samples per cell.

    Yields:
      (cell centres or edge points ``[P, 2]`` in xy, triangle index ``[P]``), the points being
      cell centres inside the triangle followed by edge samples.
    """
    xy = tris[:, :, :2]
    lo = np.floor((xy.min(axis=1) - xy_lo) / res).astype(np.int64)  # [T, 2] (col, row)
    hi = np.floor((xy.max(axis=1) - xy_lo) / res).astype(np.int64)
    lo, hi = (np.clip(lo, 0, [shape[1] - 1, shape[0] - 1]),
              np.clip(hi, 0, [shape[1] - 1, shape[0] - 1]))
    span = hi - lo + 1
    boxes = span[:, 0] * span[:, 1]
    a, b, c = xy[:, 0], xy[:, 1], xy[:, 2]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    ends = np.cumsum(boxes)
    start = 0
    while start < len(tris):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + max_pairs, side="right")), start + 1)
        t = np.repeat(np.arange(start, stop), boxes[start:stop])
        local = np.arange(len(t)) - np.repeat(ends[start:stop] - boxes[start:stop] - base,
                                              boxes[start:stop])
        col = lo[t, 0] + local % span[t, 0]
        row = lo[t, 1] + local // span[t, 0]
        px = xy_lo[0] + (col + 0.5) * res
        py = xy_lo[1] + (row + 0.5) * res
        sign = np.where(area2[t] < 0, -1.0, 1.0)
        inside = np.ones(len(t), bool)
        for u, v in ((a, b), (b, c), (c, a)):  # same side of every edge as the triangle
            cross = (v[t, 0] - u[t, 0]) * (py - u[t, 1]) - (v[t, 1] - u[t, 1]) * (px - u[t, 0])
            inside &= cross * sign >= 0
        inside &= area2[t] != 0
        pts = np.stack([px[inside], py[inside]], axis=1)
        yield pts, t[inside]
        start = stop
    for k in range(3):  # edges: every cell a triangle's boundary crosses
        u, v = xy[:, k], xy[:, (k + 1) % 3]
        n = np.maximum(1, np.ceil(np.linalg.norm(v - u, axis=1) / SAMPLE_SPACING)).astype(np.int64)
        edge_ends = np.cumsum(n + 1)
        start = 0
        while start < len(tris):
            base = edge_ends[start - 1] if start else 0
            stop = max(int(np.searchsorted(edge_ends, base + max_pairs, side="right")), start + 1)
            t = np.repeat(np.arange(start, stop), n[start:stop] + 1)
            step = np.arange(len(t)) - np.repeat(
                edge_ends[start:stop] - n[start:stop] - 1 - base, n[start:stop] + 1
            )
            f = (step / n[t])[:, None]
            yield u[t] + f * (v[t] - u[t]), t
            start = stop


def _point_cells(p: np.ndarray, xy_lo: np.ndarray, shape: tuple[int, int],
                 res: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells of points `p` in the ``shape`` grid of cell size `res` whose cell (0, 0) starts
    at `xy_lo`: (rows, cols, point index), a point near a boundary twice."""
    eps = 1e-4 / res  # geometry within 0.1 mm of a cell boundary marks both cells (format rounding)
    fy = (p[:, 1] - xy_lo[1]) / res
    fx = (p[:, 0] - xy_lo[0]) / res
    r, c = np.floor(fy).astype(np.int64), np.floor(fx).astype(np.int64)
    idx = np.arange(len(p))
    # xy_lo is a cell below the bounds, so only the shifted copies can leave the grid
    rs, cs, ids = [np.clip(r, 0, shape[0] - 1)], [np.clip(c, 0, shape[1] - 1)], [idx]
    for shift_r, shift_c, near in (
        (-1, 0, fy - r < eps), (1, 0, fy - r > 1 - eps),
        (0, -1, fx - c < eps), (0, 1, fx - c > 1 - eps),
    ):
        near = np.flatnonzero(near)
        rs.append(np.clip(r[near] + shift_r, 0, shape[0] - 1))
        cs.append(np.clip(c[near] + shift_c, 0, shape[1] - 1))
        ids.append(near)
    return np.concatenate(rs), np.concatenate(cs), np.concatenate(ids)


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
    shape = (int(np.ceil((xy_hi[1] - xy_lo[1]) / res)) + 1,
             int(np.ceil((xy_hi[0] - xy_lo[0]) / res)) + 1)

    face_rgb = np.asarray(mesh.visual.face_colors)[:, :3] if colored else None
    grid = np.full(shape, UNKNOWN, np.uint8)
    heights = np.zeros(shape, np.float32)
    colors = np.zeros(shape + (3,), np.uint8) if colored else None
    painted = np.zeros(shape, bool)
    check_samples(floor_cost(tris[floorish], res) + lattice_counts(tris[band], SAMPLE_SPACING)[1])

    def paint(p: np.ndarray, tri: np.ndarray, top: np.ndarray) -> tuple:
        """Give each cell the colour of its highest sample (equal heights: the later sample
        in lattice order), across batches through `top` (best z per cell so far); in place."""
        order = np.argsort(p[:, 2], kind="stable")
        p, tri = p[order], tri[order]
        r, c, k = _point_cells(p, xy_lo, shape, res)
        if colored:
            by_k = np.argsort(k, kind="stable")  # writes in sample order: the last one wins
            rk, ck, kk = r[by_k], c[by_k], k[by_k]
            z = p[kk, 2]
            win = z >= top[rk, ck]
            colors[rk[win], ck[win]] = face_rgb[tri[kk[win]]]
            np.maximum.at(top, (r, c), p[k, 2])
            painted[r, c] = True
        return p, r, c, k

    if floorish.any():
        floor_ids, top = np.flatnonzero(floorish), np.full(shape, -np.inf)
        level = tris[floorish][:, :, 2].mean(axis=1)  # a rug over the floor wins the colour
        for fxy, fi in floor_cells(tris[floorish], xy_lo, shape, res):
            _, r, c, _ = paint(np.column_stack([fxy, level[fi]]), floor_ids[fi], top)
            grid[r, c] = FREE
        # Close pinholes between floor samples of a coarse, tilted or noisy floor.
        filled = ndimage.binary_closing(grid == FREE, structure=np.ones((3, 3), bool),
                                        border_value=0)
        grid[filled & (grid == UNKNOWN)] = FREE
    else:  # no floor geometry: everything under the mesh's footprint is floor
        grid[:] = FREE

    if band.any():
        band_ids, top = np.flatnonzero(band), np.full(shape, -np.inf)
        for bp, bi in _batches(tris[band], SAMPLE_SPACING):
            in_band = (bp[:, 2] >= lo_band) & (bp[:, 2] <= hi_band)
            r, c, _ = _point_cells(bp[in_band], xy_lo, shape, res)
            grid[r, c] = OBSTACLE
            # Heights: the top of any band-crossing geometry in the cell; colours: of the
            # highest sample (what is seen from above).
            above = bp[:, 2] >= lo_band
            p, ra, ca, k = paint(bp[above], band_ids[bi[above]], top)
            np.maximum.at(heights, (ra, ca), np.minimum(p[k, 2], wall_height).astype(np.float32))
    _fill_solids(grid, heights, colors)
    heights[grid != OBSTACLE] = 0.0
    if colored:
        defaults = np.select([grid == FREE, grid == OBSTACLE], [0, 1], 2)
        palette = np.array([FLOOR_COLOR, WALL_COLOR, UNKNOWN_COLOR], np.uint8)
        colors[~painted] = palette[defaults[~painted]]
    return grid, heights, colors, (float(xy_lo[0]), float(xy_lo[1])), wall_height


def import_mesh(path: Path, name: str | None = None, y_up: bool = False,
                max_extent_m: float = MAX_EXTENT_M, root: Path | None = None) -> Scene:
    """Import a mesh; the kept render mesh is re-based so that the floor is at z = 0.

    `root`: the folder its materials and textures may come from (default: the file's).
    """
    mesh, colored = load_mesh(path, y_up=y_up, root=root)
    ext = mesh.bounds[1] - mesh.bounds[0]
    if max(ext[0], ext[1]) > max_extent_m:
        raise SceneError(f"mesh {path.name} is {ext[0]:.1f} m x {ext[1]:.1f} m, larger than the "
                         f"{max_extent_m:g} m limit (is it in millimetres, or Y-up?)")
    if ext[2] > max_extent_m:
        raise SceneError(f"mesh {path.name} is {ext[2]:.3g} m tall, more than the "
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
