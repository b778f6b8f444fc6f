"""Procedural apartments, offices and complexes, deterministic by seed, and the seed splits.

A layout is a set of axis-aligned rooms that tile a rectangular (apartment: sometimes
L-shaped) footprint: apartments by recursive guillotine cuts, offices as a corridor with rooms
on both sides, complexes (the `hard-*` splits: 150-400 m^2, 8-20 rooms) as a long spine
corridor with dead-end branch corridors off it and blocks of rooms cut between them, so that
many rooms open only onto other rooms. Rooms are joined by doors (>= 0.85 m) along a random
spanning tree of the room-adjacency graph (rooms on a corridor open onto it), plus a few extra
doors that make loops (fewer in a complex: dead ends). Furniture comes in two kinds so that
the 0.25-1.5 m obstacle band matters: tables and sofas below the 1.25 m camera, shelves and
cabinets above it (a complex is more cluttered). Each room has its own wall and floor colour
so that RGB frames carry information.
"""

from __future__ import annotations

import colorsys
import dataclasses

import numpy as np
from scipy import ndimage

from lab.scenes.build import finalize_scene
from lab.scenes.scene import FREE, OBSTACLE, RESOLUTION, Scene, SceneError

KINDS = ("apartment", "office", "complex")
SPLITS: dict[str, range] = {
    "train": range(0, 10_000),
    "val": range(10_000, 10_100),
    "test": range(20_000, 20_100),
    "hard-train": range(30_000, 40_000),
    "hard-val": range(40_000, 40_100),
    "hard-test": range(50_000, 50_100),
}
# The kind a split draws (None: apartment or office, by the seed).
SPLIT_KINDS: dict[str, str | None] = {
    "train": None, "val": None, "test": None,
    "hard-train": "complex", "hard-val": "complex", "hard-test": "complex",
}
EXPLORABLE_RANGE_M2 = (25.0, 150.0)
COMPLEX_RANGE_M2 = (150.0, 400.0)
COMPLEX_ROOMS = (8, 20)
MAX_SIDE_M = 24.0  # the env's map frame is ANS's 24 m full map

_MARGIN = 2  # solid cells around the footprint
_A, _B = 2, 1  # wall cells on the low / high side of a room boundary (0.15 m walls)
_MIN_ROOM = 48  # cells (2.4 m)
_EXTERIOR_COLOR = (70, 70, 74)
_FURNITURE_COLORS = np.array([
    (139, 94, 60), (92, 64, 51), (222, 214, 196), (40, 40, 44), (60, 82, 120),
    (150, 48, 40), (70, 110, 80), (200, 170, 90), (120, 120, 126), (176, 128, 84),
], np.uint8)


@dataclasses.dataclass(frozen=True)
class _Room:
    r0: int
    r1: int
    c0: int
    c1: int
    corridor: bool = False

    @property
    def rows(self) -> int:
        return self.r1 - self.r0

    @property
    def cols(self) -> int:
        return self.c1 - self.c0


def _bsp(rng: np.random.Generator, room: _Room, k: int) -> list[_Room]:
    """Split `room` into up to `k` rooms by guillotine cuts."""
    if k <= 1:
        return [room]
    k1 = int(rng.integers(1, k))
    frac = k1 / k * rng.uniform(0.85, 1.15)
    axes = [0, 1] if room.rows >= room.cols else [1, 0]
    if rng.random() < 0.25:
        axes.reverse()
    for axis in axes:
        length = room.rows if axis == 0 else room.cols
        cut = int(round(length * frac))
        cut = int(np.clip(cut, _MIN_ROOM, length - _MIN_ROOM))
        if length < 2 * _MIN_ROOM:
            continue
        if axis == 0:
            a = _Room(room.r0, room.r0 + cut, room.c0, room.c1)
            b = _Room(room.r0 + cut, room.r1, room.c0, room.c1)
        else:
            a = _Room(room.r0, room.r1, room.c0, room.c0 + cut)
            b = _Room(room.r0, room.r1, room.c0 + cut, room.c1)
        return _bsp(rng, a, k1) + _bsp(rng, b, k - k1)
    return [room]


def _strip(rng: np.random.Generator, r0: int, r1: int, c0: int, c1: int, k: int) -> list[_Room]:
    """`k` rooms side by side along columns [c0, c1)."""
    k = max(1, min(k, (c1 - c0) // _MIN_ROOM))
    w = rng.dirichlet(np.full(k, 6.0)) * (c1 - c0 - k * _MIN_ROOM)
    edges = c0 + np.concatenate([[0], np.cumsum(w + _MIN_ROOM)]).round().astype(int)
    edges[-1] = c1
    return [_Room(r0, r1, int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def _office(rng: np.random.Generator, rows: int, cols: int, n: int) -> list[_Room]:
    corridor_w = int(rng.integers(30, 44))  # 1.5-2.2 m
    if rows < 2 * _MIN_ROOM + corridor_w:  # too narrow for two sides: one row of rooms
        return [_Room(0, corridor_w, 0, cols, corridor=True)] + _strip(
            rng, corridor_w, rows, 0, cols, n - 1
        )
    low = int(rng.integers(_MIN_ROOM, rows - corridor_w - _MIN_ROOM + 1))
    n_low = max(1, (n - 1) // 2 + int(rng.integers(0, 2)) * ((n - 1) % 2))
    rooms = [_Room(low, low + corridor_w, 0, cols, corridor=True)]
    rooms += _strip(rng, 0, low, 0, cols, n_low)
    rooms += _strip(rng, low + corridor_w, rows, 0, cols, max(1, n - 1 - n_low))
    return rooms


def _complex(rng: np.random.Generator, rows: int, cols: int, n: int) -> list[_Room]:
    """A spine corridor along the long side (columns; ``rows <= cols``), one or two branch
    corridors off it that end at the footprint's edge, and the blocks between them cut into
    `n` rooms in all, in proportion to their area."""
    spine_w = int(rng.integers(30, 41))  # 1.5-2 m
    low = int(rng.integers(2 * _MIN_ROOM, max(2 * _MIN_ROOM + 1, rows - spine_w - 2 * _MIN_ROOM)))
    rooms = [_Room(low, low + spine_w, 0, cols, corridor=True)]
    blocks = []
    for r0, r1 in ((0, low), (low + spine_w, rows)):
        if r1 - r0 < _MIN_ROOM:
            continue
        branch_w = int(rng.integers(28, 37))
        span = cols - branch_w - 2 * _MIN_ROOM
        if r1 - r0 >= 2 * _MIN_ROOM and span > 0 and rng.random() < 0.8:
            bc = _MIN_ROOM + int(rng.integers(0, span + 1))
            rooms.append(_Room(r0, r1, bc, bc + branch_w, corridor=True))
            blocks += [_Room(r0, r1, 0, bc), _Room(r0, r1, bc + branch_w, cols)]
        else:
            blocks.append(_Room(r0, r1, 0, cols))
    areas = np.array([b.rows * b.cols for b in blocks], np.float64)
    shares = np.maximum(1, np.round(areas / areas.sum() * n)).astype(int)
    for block, k in zip(blocks, shares):
        rooms += _bsp(rng, block, int(k))
    return rooms


def _shared(a: _Room, b: _Room) -> tuple[int, int, int, int] | None:
    """(axis, boundary, lo, hi) of the wall `a` and `b` share, or None.

    axis 1: a vertical boundary at column `boundary`, overlapping rows [lo, hi); axis 0: a
    horizontal boundary at row `boundary`, overlapping columns [lo, hi).
    """
    if a.c1 == b.c0 or b.c1 == a.c0:
        lo, hi = max(a.r0, b.r0), min(a.r1, b.r1)
        return (1, a.c1 if a.c1 == b.c0 else a.c0, lo, hi) if hi > lo else None
    if a.r1 == b.r0 or b.r1 == a.r0:
        lo, hi = max(a.c0, b.c0), min(a.c1, b.c1)
        return (0, a.r1 if a.r1 == b.r0 else a.r0, lo, hi) if hi > lo else None
    return None


def _door(rng: np.random.Generator, grid: np.ndarray, wall: tuple[int, int, int, int],
          keepout: np.ndarray) -> bool:
    axis, at, lo, hi = wall
    width = int(rng.integers(17, 23))  # 0.85-1.1 m
    first, last = lo + _A + 3, hi - _B - 3 - width
    if last < first:
        return False
    start = int(rng.integers(first, last + 1))
    sl = (slice(at - _B, at + _A), slice(start, start + width))
    if axis == 1:
        sl = sl[::-1]
    grid[sl] = FREE
    pad = 18  # keep furniture 0.9 m from a door
    r, c = sl
    keepout[max(r.start - pad, 0):r.stop + pad, max(c.start - pad, 0):c.stop + pad] = True
    return True


def _connect(rng: np.random.Generator, rooms: list[_Room], grid: np.ndarray,
             keepout: np.ndarray, extra: float) -> None:
    """Doors along a random spanning tree of the adjacency graph, plus extra loops."""
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            wall = _shared(rooms[i], rooms[j])
            if wall is not None and wall[3] - wall[2] >= _A + _B + 6 + 23:
                corridor = rooms[i].corridor or rooms[j].corridor
                edges.append((rng.random() - (1.0 if corridor else 0.0), i, j, wall))
    edges.sort(key=lambda e: e[0])
    parent = list(range(len(rooms)))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for _, i, j, wall in edges:
        ri, rj = find(i), find(j)
        if ri != rj:
            if _door(rng, grid, wall, keepout):
                parent[ri] = rj
        elif rng.random() < extra:
            _door(rng, grid, wall, keepout)


def _palette(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-room (wall, floor) RGB colours with well-separated hues. Returns two [n, 3] uint8."""
    hues = (rng.random() + np.arange(n) / n + rng.uniform(-0.2, 0.2, n) / max(n, 1)) % 1.0
    hues = rng.permutation(hues)
    walls, floors = [], []
    for h in hues:
        walls.append(colorsys.hsv_to_rgb(h, rng.uniform(0.15, 0.45), rng.uniform(0.78, 0.95)))
        floors.append(colorsys.hsv_to_rgb((h + rng.uniform(-0.08, 0.08)) % 1.0,
                                          rng.uniform(0.3, 0.6), rng.uniform(0.4, 0.7)))
    to8 = lambda x: (np.asarray(x) * 255).round().astype(np.uint8)  # noqa: E731
    return to8(walls), to8(floors)


def _furnish(rng: np.random.Generator, room: _Room, grid: np.ndarray, heights: np.ndarray,
             colors: np.ndarray, occupied: np.ndarray, keepout: np.ndarray,
             clutter: float = 1.0) -> None:
    """Shelves against walls (above the camera) and tables/sofas inside (below it); `clutter`
    scales how many low pieces a room of a given area may get."""
    r0, r1, c0, c1 = room.r0 + _A, room.r1 - _B, room.c0 + _A, room.c1 - _B
    clear = 12  # 0.6 m free ring between pieces

    def place(pr0: int, pc0: int, dr: int, dc: int, height: float) -> bool:
        if pr0 < r0 or pc0 < c0 or pr0 + dr > r1 or pc0 + dc > c1:
            return False
        ring = (slice(max(pr0 - clear, 0), pr0 + dr + clear),
                slice(max(pc0 - clear, 0), pc0 + dc + clear))
        if occupied[ring].any() or keepout[pr0:pr0 + dr, pc0:pc0 + dc].any():
            return False
        fp = (slice(pr0, pr0 + dr), slice(pc0, pc0 + dc))
        grid[fp] = OBSTACLE
        heights[fp] = height
        colors[fp] = _FURNITURE_COLORS[rng.integers(len(_FURNITURE_COLORS))]
        occupied[fp] = True
        return True

    area_m2 = (r1 - r0) * (c1 - c0) * RESOLUTION**2
    n_tall = int(rng.integers(0, 2 + int(area_m2 // 12)))
    n_low = int(rng.integers(0 if room.corridor else 1, 2 + int(area_m2 * clutter // 10)))
    if room.corridor:
        n_tall, n_low = min(n_tall, 2), 0
    for _ in range(n_tall):
        for _attempt in range(6):
            length, depth = int(rng.integers(16, 41)), int(rng.integers(6, 11))
            side = int(rng.integers(4))
            if side < 2:  # against the bottom or top wall
                pc0 = int(rng.integers(c0, max(c0 + 1, c1 - length)))
                pr0 = r0 if side == 0 else r1 - depth
                dr, dc = depth, length
            else:
                pr0 = int(rng.integers(r0, max(r0 + 1, r1 - length)))
                pc0 = c0 if side == 2 else c1 - depth
                dr, dc = length, depth
            if place(pr0, pc0, dr, dc, float(rng.uniform(1.6, 2.2))):
                break
    for _ in range(n_low):
        for _attempt in range(6):
            dr, dc = int(rng.integers(12, 33)), int(rng.integers(12, 33))
            pr0 = int(rng.integers(r0 + clear, max(r0 + clear + 1, r1 - clear - dr)))
            pc0 = int(rng.integers(c0 + clear, max(c0 + clear + 1, c1 - clear - dc)))
            if place(pr0, pc0, dr, dc, float(rng.uniform(0.4, 0.8))):
                break


def _layout(
    rng: np.random.Generator, kind: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """One attempt: (grid, heights, colors, wall_height)."""
    if kind == "complex":
        rows, cols, rooms = _complex_footprint(rng)
        return _build(rng, rows, cols, rooms, extra_doors=0.08, clutter=1.6)
    target = rng.uniform(28.0, 140.0)  # explorable m^2 aimed at
    gross = target * rng.uniform(1.35, 1.6)  # footprint m^2 incl. walls, furniture, clearance
    aspect = rng.uniform(1.0, 2.6 if kind == "office" else 1.7)
    side_max = MAX_SIDE_M - 2 * _MARGIN * RESOLUTION - 0.1
    w_m = float(np.clip(np.sqrt(gross * aspect), 4.0, side_max))
    h_m = float(np.clip(gross / w_m, 4.0, side_max))
    cols, rows = int(w_m / RESOLUTION), int(h_m / RESOLUTION)
    if rng.random() < 0.5:
        rows, cols = cols, rows
    n = int(np.clip(round(gross / rng.uniform(9.0, 20.0)), 2, 8))

    if kind == "office":
        rooms = _office(rng, rows, cols, max(n, 3))
    else:
        rooms = _bsp(rng, _Room(0, rows, 0, cols), n)
    # L-shapes: drop a corner room (apartments of 4+ rooms), if the rest stays connected.
    if kind == "apartment" and len(rooms) >= 4 and rng.random() < 0.35:
        corners = [i for i, r in enumerate(rooms)
                   if (r.r0 == 0 or r.r1 == rows) and (r.c0 == 0 or r.c1 == cols)]
        drop = int(rng.choice(corners))
        rest = rooms[:drop] + rooms[drop + 1:]
        adj = np.zeros((len(rest), len(rest)), bool)
        for i in range(len(rest)):
            for j in range(len(rest)):
                wall = _shared(rest[i], rest[j]) if i != j else None
                adj[i, j] = wall is not None and wall[3] - wall[2] >= _A + _B + 6 + 23
        if _connected(adj):
            rooms = rest
    return _build(rng, rows, cols, rooms, extra_doors=0.3, clutter=1.0)


def _complex_footprint(rng: np.random.Generator) -> tuple[int, int, list[_Room]]:
    """(rows, cols, rooms) of a complex: 210-560 m^2 of footprint for 150-400 m^2 of floor,
    8-20 rooms besides the corridors."""
    side_max = MAX_SIDE_M - 2 * _MARGIN * RESOLUTION - 0.1
    gross = rng.uniform(1.4, 1.55) * rng.uniform(165.0, 370.0)
    aspect = rng.uniform(1.0, 1.6)
    w_m = float(np.clip(np.sqrt(gross * aspect), 10.0, side_max))
    h_m = float(np.clip(gross / w_m, 10.0, side_max))
    cols, rows = int(w_m / RESOLUTION), int(h_m / RESOLUTION)
    for _attempt in range(10):  # blocks too small to cut give fewer rooms than asked for
        rooms = _complex(rng, rows, cols, int(rng.integers(COMPLEX_ROOMS[0], COMPLEX_ROOMS[1] + 1)))
        if COMPLEX_ROOMS[0] <= sum(not r.corridor for r in rooms) <= COMPLEX_ROOMS[1]:
            break
    if rng.random() < 0.5:  # the spine runs along rows or columns
        rows, cols = cols, rows
        rooms = [_Room(r.c0, r.c1, r.r0, r.r1, r.corridor) for r in rooms]
    return rows, cols, rooms


def _build(
    rng: np.random.Generator, rows: int, cols: int, rooms: list[_Room], extra_doors: float,
    clutter: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Walls, doors, colours and furniture of `rooms` tiling a rows x cols footprint."""
    m = _MARGIN
    shape = (rows + 2 * m, cols + 2 * m)
    rooms = [_Room(r.r0 + m, r.r1 + m, r.c0 + m, r.c1 + m, r.corridor) for r in rooms]
    wall_height = float(rng.uniform(2.4, 2.8))
    grid = np.full(shape, OBSTACLE, np.uint8)
    label = np.zeros(shape, np.int32)  # room id + 1 of each room interior cell
    for k, r in enumerate(rooms):
        grid[r.r0 + _A:r.r1 - _B, r.c0 + _A:r.c1 - _B] = FREE
        label[r.r0 + _A:r.r1 - _B, r.c0 + _A:r.c1 - _B] = k + 1
    keepout = np.zeros(shape, bool)
    _connect(rng, rooms, grid, keepout, extra=extra_doors)

    # Colour every cell after its nearest room interior: walls take that room's wall colour on
    # their face, free cells its floor colour; the outside of the footprint stays neutral.
    wall_rgb, floor_rgb = _palette(rng, len(rooms))
    idx = ndimage.distance_transform_edt(label == 0, return_distances=False, return_indices=True)
    nearest = label[idx[0], idx[1]] - 1  # [H, W] room index
    colors = np.where((grid == FREE)[..., None], floor_rgb[nearest], wall_rgb[nearest])
    inside = np.zeros(shape, bool)
    for r in rooms:
        inside[r.r0:r.r1, r.c0:r.c1] = True
    colors[~inside] = _EXTERIOR_COLOR
    heights = np.where(grid == FREE, 0.0, wall_height).astype(np.float32)

    occupied = np.zeros(shape, bool)
    for r in rooms:
        _furnish(rng, r, grid, heights, colors, occupied, keepout, clutter)
    return grid, heights, colors.astype(np.uint8), wall_height


def _connected(adj: np.ndarray) -> bool:
    seen, todo = {0}, [0]
    while todo:
        i = todo.pop()
        for j in np.nonzero(adj[i])[0]:
            if int(j) not in seen:
                seen.add(int(j))
                todo.append(int(j))
    return len(seen) == len(adj)


def generate(seed: int, kind: str | None = None) -> Scene:
    """The scene of `seed`: an apartment or office (chosen by the seed when `kind` is None),
    or a complex.

    Deterministic: the same (seed, kind) always gives the same scene. Explorable area is in
    [25, 150] m^2 (a complex: [150, 400] m^2) and the extent at most 24 m a side.
    """
    if kind is not None and kind not in KINDS:
        raise SceneError(f"unknown scene kind {kind!r}; choose one of {', '.join(KINDS)}")
    seed = int(seed)
    if seed < 0:
        raise SceneError(f"scene seed must be >= 0, got {seed}")
    rng = np.random.default_rng([seed, 0x5CE7E])
    kind = kind or ("apartment" if rng.random() < 0.6 else "office")
    for _attempt in range(20):
        grid, heights, colors, wall_height = _layout(rng, kind)
        try:
            scene = finalize_scene(f"{kind}-{seed}", f"generated:{kind}:{seed}", grid,
                                   heights=heights, colors=colors, wall_height=wall_height)
        except SceneError:
            continue
        lo, hi = COMPLEX_RANGE_M2 if kind == "complex" else EXPLORABLE_RANGE_M2
        if lo <= scene.explorable_m2 <= hi:
            return scene
    raise SceneError(f"could not generate a {kind} for seed {seed}")  # pragma: no cover


def split_scene(split: str, index: int) -> Scene:
    """The `index`-th scene of `split` (one of `SPLITS`); the index wraps around."""
    if split not in SPLITS:
        raise SceneError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    seeds = SPLITS[split]
    seed = seeds[int(index) % len(seeds)]
    scene = generate(seed, SPLIT_KINDS[split])
    return dataclasses.replace(scene, name=f"{split}-{int(index) % len(seeds)}",
                               source=f"generated:{split}:{int(index) % len(seeds)}:seed={seed}")
