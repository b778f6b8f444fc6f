"""Exact first-person rendering of a 2.5-D scene (a heightfield of cells) by ray casting.

Every grid-derived scene is a heightfield: each cell holds a column from the floor up to its
height (0 on open floor), under a flat ceiling at the wall height. For a level pinhole camera
the image column ``u`` is the vertical fan of rays above one horizontal ray, so one 2-D DDA walk
through the grid per column finds every surface the column sees, front to back:

- the front face of a cell's column, at the entry distance ``t_in``, covers the rows whose
  height ``cam_h + y_c * t_in`` lies in ``[0, h]``;
- the top of a column lower than the camera (the floor is a column of height 0) covers the
  rows whose ray crosses height ``h`` between ``t_in`` and ``t_out``;
- the ceiling over any cell lower than it covers the rows crossing the ceiling height there.

Because everything rises from the floor or hangs at the ceiling, the rows filled so far in a
column are always one run from the bottom and one from the top, so each pixel is assigned to
the first surface its ray meets: the result is exact (up to float rounding), not sampled.
``t`` is measured along the optical axis (the ray direction has a unit forward component), so it
is directly the z-depth that ANS's depth sensor reports.
"""

from __future__ import annotations

import math

import numba

MAX_DEPTH = 10.0  # metres; the sensor clips here, as Habitat's does
CEILING_RGB = (232, 230, 224)


# Kept whole: a numba kernel, one jitted loop nest; helper calls inside it would cost per ray.
@numba.njit(cache=True, fastmath=False, nogil=True)
def raycast_heightfield(
    heights,  # [H, W] float32 metres
    colors,  # [H, W, 3] uint8
    ox,
    oy,
    res,  # grid origin (m) and metres per cell
    x,
    y,
    heading,  # camera pose in the scene frame
    cam_h,
    ceil_h,  # camera and ceiling height (m)
    size,  # square frame side in pixels
    want_rgb,  # also write colours
    depth_out,  # [S, S] float32, written
    rgb_out,  # [S, S, 3] uint8, written when want_rgb
    col_step=1,  # render only columns 0, col_step, 2*col_step, ... (the others are left as is)
):
    H, W = heights.shape
    f = size / 2.0  # 90 deg horizontal and vertical field of view
    c0 = size / 2.0 - 0.5
    fx, fy = math.cos(heading), math.sin(heading)
    rx, ry = math.sin(heading), -math.cos(heading)  # image right
    px = (x - ox) / res
    py = (y - oy) / res
    up = ceil_h - cam_h
    for u in range(0, size, col_step):
        xc = (u - c0) / f
        dx = (fx + xc * rx) / res  # cells per metre of z-depth
        dy = (fy + xc * ry) / res
        j = int(math.floor(px))
        i = int(math.floor(py))
        if dx > 0:
            step_j = 1
            t_max_x = (j + 1 - px) / dx
            t_dx = 1.0 / dx
        elif dx < 0:
            step_j = -1
            t_max_x = (j - px) / dx
            t_dx = -1.0 / dx
        else:
            step_j = 0
            t_max_x = 1e30
            t_dx = 1e30
        if dy > 0:
            step_i = 1
            t_max_y = (i + 1 - py) / dy
            t_dy = 1.0 / dy
        elif dy < 0:
            step_i = -1
            t_max_y = (i - py) / dy
            t_dy = -1.0 / dy
        else:
            step_i = 0
            t_max_y = 1e30
            t_dy = 1e30
        vb = size  # rows >= vb are filled (from the bottom)
        vt = 0  # rows < vt are filled (from the top)
        t_in = 0.0
        side = 0  # 0: entered across an x boundary (face normal along x), 1: along y
        while vt < vb:
            inside = 0 <= i < H and 0 <= j < W
            h = heights[i, j] if inside else ceil_h
            if t_max_x < t_max_y:
                t_out = t_max_x
            else:
                t_out = t_max_y
            cr = 90
            cg = 90
            cb = 94
            if inside and want_rgb:
                cr = colors[i, j, 0]
                cg = colors[i, j, 1]
                cb = colors[i, j, 2]
            # front face at t_in
            if h > 0.0 and t_in > 0.0:
                top = h - cam_h
                vmin = int(math.ceil(c0 - f * top / t_in))
                if vmin < vt:
                    vmin = vt
                if vmin < vb:
                    d = t_in if t_in < MAX_DEPTH else MAX_DEPTH
                    shade = 1.0
                    if want_rgb:
                        shade = (0.78 if side == 0 else 1.0) * (0.55 + 0.45 * math.exp(-t_in / 6.0))
                    for v in range(vmin, vb):
                        depth_out[v, u] = d
                        if want_rgb:
                            rgb_out[v, u, 0] = min(255, int(cr * shade))
                            rgb_out[v, u, 1] = min(255, int(cg * shade))
                            rgb_out[v, u, 2] = min(255, int(cb * shade))
                    vb = vmin
            # top surface (floor when h == 0) between t_in and t_out
            if h < cam_h and vt < vb and t_out > 0.0:
                below = h - cam_h  # < 0
                vmin = int(math.ceil(c0 - f * below / t_out))
                if vmin < vt:
                    vmin = vt
                for v in range(vmin, vb):
                    yc = (c0 - v) / f
                    d = below / yc
                    if d > MAX_DEPTH:
                        d = MAX_DEPTH
                    depth_out[v, u] = d
                    if want_rgb:
                        shade = (0.92 if h > 0.0 else 0.86) * (0.55 + 0.45 * math.exp(-d / 6.0))
                        rgb_out[v, u, 0] = min(255, int(cr * shade))
                        rgb_out[v, u, 1] = min(255, int(cg * shade))
                        rgb_out[v, u, 2] = min(255, int(cb * shade))
                if vmin < vb:
                    vb = vmin
            # ceiling between t_in and t_out
            if h < ceil_h and vt < vb and t_out > 0.0:
                vmax = int(math.floor(c0 - f * up / t_out))
                if vmax > vb - 1:
                    vmax = vb - 1
                for v in range(vt, vmax + 1):
                    yc = (c0 - v) / f
                    d = up / yc
                    if d > MAX_DEPTH:
                        d = MAX_DEPTH
                    depth_out[v, u] = d
                    if want_rgb:
                        shade = 0.6 + 0.4 * math.exp(-d / 6.0)
                        rgb_out[v, u, 0] = int(CEILING_RGB[0] * shade)
                        rgb_out[v, u, 1] = int(CEILING_RGB[1] * shade)
                        rgb_out[v, u, 2] = int(CEILING_RGB[2] * shade)
                if vmax + 1 > vt:
                    vt = vmax + 1
            if not inside:
                break  # outside the grid is solid wall: the front face filled the column
            t_in = t_out
            if t_max_x < t_max_y:
                j += step_j
                t_max_x += t_dx
                side = 0
            else:
                i += step_i
                t_max_y += t_dy
                side = 1
