"""Seeded procedural apartments and small offices (the embedded stand-in for Gibson scenes).

``generate(seed, kind, clutter)`` builds, with NumPy only and one ``default_rng(seed)``:
1. a rectangular footprint of 40-250 m2, walls 10-15 cm thick, ceiling 2.5-2.8 m;
2. rooms by guillotine splits (offices and most apartments: a corridor strip first), 3-12 rooms;
3. a random spanning tree over rooms sharing a wall: each tree edge is an open door 0.7-1.2 m wide
   under a lintel (opening top 2.0-2.1 m) or, sometimes, a wide opening with no frame (open plan);
   some other shared walls get closed doors (seen, not passable), plus a closed entrance door;
4. furniture (beds, sofas, tables, desks, shelves, wardrobes, counters, chairs) up to a floor
   fraction of ``0.4 * clutter`` per room, never blocking the way between doors (checked with the
   robot's radius), and door-like hard negatives: wardrobes, dark panels and windows in walls,
   narrow passages between two tall shelves.
Ground truth: the room id of every free cell (door openings go to the nearest room); the door list.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from roomseg_jax.sim.scene import (BAND_NONE, CELL_M, CEILING_SURFACE, NO_SURFACE, Scene, SurfaceKind,
                                   validate_scene)

ROBOT_RADIUS_CELLS = 4  # 0.18 m robot radius, rounded up, for the reachability check
KINDS = ("apartment", "office")

# name: (depth m, length m, height m, against a wall, SurfaceKind, palette)
_FURNITURE = {
    "bed": ((1.4, 2.0), (1.9, 2.1), (0.45, 0.6), True, SurfaceKind.FURNITURE, "fabric"),
    "sofa": ((0.8, 1.0), (1.6, 2.4), (0.75, 0.9), True, SurfaceKind.FURNITURE, "fabric"),
    "table": ((0.8, 1.0), (1.0, 1.8), (0.72, 0.78), False, SurfaceKind.FURNITURE, "wood"),
    "desk": ((0.6, 0.8), (1.2, 1.6), (0.72, 0.76), True, SurfaceKind.FURNITURE, "wood"),
    "shelf": ((0.3, 0.45), (0.8, 2.0), (1.6, 2.2), True, SurfaceKind.FURNITURE, "wood"),
    "wardrobe": ((0.55, 0.65), (0.9, 2.0), (1.9, 2.3), True, SurfaceKind.DISTRACTOR, "door"),
    "cabinet": ((0.45, 0.65), (0.8, 2.4), (0.8, 1.1), True, SurfaceKind.FURNITURE, "wood"),
    "chair": ((0.4, 0.5), (0.4, 0.5), (0.45, 0.9), False, SurfaceKind.FURNITURE, "fabric"),
}
_PALETTES = {
    "wall": [(0.92, 0.91, 0.88), (0.85, 0.86, 0.82), (0.93, 0.88, 0.78), (0.78, 0.82, 0.86), (0.88, 0.80, 0.76)],
    "floor": [(0.62, 0.47, 0.32), (0.72, 0.60, 0.45), (0.55, 0.55, 0.55), (0.80, 0.78, 0.72), (0.45, 0.35, 0.28)],
    "wood": [(0.55, 0.40, 0.26), (0.75, 0.62, 0.45), (0.35, 0.25, 0.18), (0.85, 0.85, 0.82)],
    "fabric": [(0.35, 0.40, 0.55), (0.60, 0.30, 0.28), (0.45, 0.50, 0.40), (0.70, 0.68, 0.62), (0.25, 0.25, 0.28)],
    "door": [(0.45, 0.30, 0.20), (0.92, 0.92, 0.90), (0.60, 0.45, 0.30), (0.30, 0.30, 0.32)],
    "frame": [(0.95, 0.95, 0.93), (0.40, 0.28, 0.18), (0.55, 0.55, 0.57)],
    "window": [(0.62, 0.78, 0.92), (0.80, 0.88, 0.95)],
}


@dataclasses.dataclass
class _Surfaces:
    """Grows the surface tables; rows 0 (none) and 1 (ceiling) are fixed."""

    kind: list = dataclasses.field(default_factory=lambda: [SurfaceKind.NONE, SurfaceKind.CEILING])
    rgb: list = dataclasses.field(default_factory=lambda: [(0.0, 0.0, 0.0), (0.95, 0.95, 0.95)])
    door: list = dataclasses.field(default_factory=lambda: [-1, -1])
    band: list = dataclasses.field(default_factory=lambda: [(-BAND_NONE, BAND_NONE)] * 2)
    band_surface: list = dataclasses.field(default_factory=lambda: [NO_SURFACE, CEILING_SURFACE])

    def add(self, kind, rgb, door=-1, band=(-BAND_NONE, BAND_NONE), band_surface=NO_SURFACE) -> int:
        self.kind.append(int(kind)); self.rgb.append(tuple(np.clip(rgb, 0, 1)))  # noqa: E702
        self.door.append(door); self.band.append(band); self.band_surface.append(band_surface)  # noqa: E702
        return len(self.kind) - 1


def _colour(rng, palette: str, jitter: float = 0.06):
    base = np.asarray(_PALETTES[palette][rng.integers(len(_PALETTES[palette]))])
    return tuple(np.clip(base + rng.normal(0, jitter, 3), 0, 1))


def _split_band(rng, lo: int, hi: int, n: int, wall: int, min_side: int) -> list[tuple[int, int]]:
    """Cuts [lo, hi) into n spans >= min_side separated by ``wall`` cells (fewer if it must)."""
    n = max(1, min(n, (hi - lo + wall) // (min_side + wall)))
    free = hi - lo - (n - 1) * wall - n * min_side
    extra = rng.dirichlet(np.ones(n) * 3.0) * free
    spans, start = [], lo
    for i in range(n):
        size = min_side + int(extra[i]) if i < n - 1 else hi - start
        spans.append((start, start + size))
        start += size + wall
    return spans


def _layout(rng, kind: str, H: int, W: int, wall: int, n_rooms: int) -> tuple[list, int]:
    """Room rectangles (r0, c0, r1, c1), interior cells, and the corridor's index (-1: none)."""
    min_side = int(2.2 / CELL_M)
    lo_r, lo_c, hi_r, hi_c = wall, wall, H - wall, W - wall
    if kind == "office" or rng.random() < 0.6:
        width = int(rng.uniform(1.3, 2.0 if kind == "office" else 1.5) / CELL_M)
        pos = rng.uniform(0.35, 0.65) if kind == "office" else rng.uniform(0.2, 0.8)
        mid = int(lo_r + pos * (hi_r - lo_r - width))
        mid = int(np.clip(mid, lo_r + min_side + wall, hi_r - min_side - wall - width))
        rooms = [(mid, lo_c, mid + width, hi_c)]
        bands = [(lo_r, mid - wall), (mid + width + wall, hi_r)]
        areas = np.array([b[1] - b[0] for b in bands], float)
        n_side = max(2, n_rooms - 1)
        n_top = int(np.clip(round(n_side * areas[0] / areas.sum()), 1, n_side - 1))
        for (r0, r1), n in zip(bands, (n_top, n_side - n_top)):
            for c0, c1 in _split_band(rng, lo_c, hi_c, n, wall, min_side):
                rooms.append((r0, c0, r1, c1))
        return rooms, 0
    rooms = [(lo_r, lo_c, hi_r, hi_c)]
    while len(rooms) < n_rooms:
        order = np.argsort([-(r1 - r0) * (c1 - c0) for r0, c0, r1, c1 in rooms])
        for i in order:
            r0, c0, r1, c1 = rooms[i]
            along_rows = (r1 - r0) >= (c1 - c0)
            lo, hi = (r0, r1) if along_rows else (c0, c1)
            if hi - lo >= 2 * min_side + wall:
                (a0, a1), (b0, b1) = _split_band(rng, lo, hi, 2, wall, min_side)
                rooms[i:i + 1] = ([(a0, c0, a1, c1), (b0, c0, b1, c1)] if along_rows
                                  else [(r0, a0, r1, a1), (r0, b0, r1, b1)])
                break
        else:
            break
    return rooms, -1


def _shared_walls(rooms: list, wall: int, min_len: int) -> list[tuple]:
    """(a, b, axis, wall_start, lo, hi): rooms a, b separated by a wall of ``wall`` cells.

    axis 0: a horizontal wall occupying rows [wall_start, wall_start + wall), shared cols [lo, hi);
    axis 1: a vertical wall occupying cols [wall_start, ...), shared rows [lo, hi)."""
    out = []
    for a, (ar0, ac0, ar1, ac1) in enumerate(rooms):
        for b, (br0, bc0, br1, bc1) in enumerate(rooms):
            if ar1 + wall == br0 and min(ac1, bc1) - max(ac0, bc0) >= min_len:
                out.append((a, b, 0, ar1, max(ac0, bc0), min(ac1, bc1)))
            if ac1 + wall == bc0 and min(ar1, br1) - max(ar0, br0) >= min_len:
                out.append((a, b, 1, ac1, max(ar0, br0), min(ar1, br1)))
    return out


def _wall_slab(axis: int, start: int, wall: int, lo: int, hi: int) -> tuple[slice, slice]:
    across = slice(start, start + wall)
    return (across, slice(lo, hi)) if axis == 0 else (slice(lo, hi), across)


def _door_segment(axis, start, wall, o0, o1) -> list[float]:
    mid = start + wall / 2.0
    return [mid, o0, mid, o1] if axis == 0 else [o0, mid, o1, mid]


@dataclasses.dataclass
class _Grid:
    top: np.ndarray
    bottom: np.ndarray
    surface: np.ndarray
    ceiling: float
    furniture: np.ndarray  # bool[H, W] cells holding furniture


def _place_doors(rng, grid: _Grid, surf: _Surfaces, rooms, walls, corridor, wall, door_top, kind, wall_rgb):
    """Opens the spanning tree's walls (doors / open-plan openings), closes a few others.
    Returns the door list, open flags, the opening cells (for keep-out and GT) and whether every
    room is reachable."""
    parent = list(range(len(rooms)))

    def find(i):
        while parent[i] != i:
            i = parent[i]
        return i

    order = rng.permutation(len(walls))
    order = sorted(order, key=lambda i: 0 if corridor in walls[i][:2] else 1)  # corridor edges first
    doors, is_open, openings = [], [], np.zeros(grid.top.shape, bool)
    frame_like_wall = rng.random() < 0.4
    frame_rgb = wall_rgb if frame_like_wall else _colour(rng, "frame")
    open_plan_p = 0.25 if kind == "apartment" else 0.1
    for i in order:
        a, b, axis, start, lo, hi = walls[i]
        tree = find(a) != find(b)
        if not tree and rng.random() > 0.3:
            continue
        length = hi - lo
        if tree and a != corridor and b != corridor and length >= int(2.2 / CELL_M) and rng.random() < open_plan_p:
            w = int(rng.uniform(1.5, min(3.5, length * CELL_M - 0.3)) / CELL_M)
            o0 = int(rng.integers(lo + 3, hi - 3 - w + 1))
            sl = _wall_slab(axis, start, wall, o0, o0 + w)
            grid.top[sl] = 0.0
            grid.surface[sl] = NO_SURFACE
            openings[sl] = True
            parent[find(a)] = find(b)
            continue
        w = min(int(round(rng.uniform(0.7, 1.2) / CELL_M)), length - 8)
        if w * CELL_M < 0.7 - 1e-9:
            continue
        if tree:
            parent[find(a)] = find(b)
        o0 = int(rng.integers(lo + 3, hi - 3 - w + 1))
        d = len(doors)
        frame = surf.add(SurfaceKind.DOOR_FRAME, np.asarray(frame_rgb) + rng.normal(0, 0.02, 3), door=d)
        for jamb in (o0 - 1, o0 + w):
            grid.surface[_wall_slab(axis, start, wall, jamb, jamb + 1)] = frame
        sl = _wall_slab(axis, start, wall, o0, o0 + w)
        if tree:
            grid.top[sl], grid.bottom[sl], grid.surface[sl] = grid.ceiling, door_top, frame
            openings[sl] = True
        else:
            leaf = surf.add(SurfaceKind.DOOR_CLOSED, _colour(rng, "door"), door=d, band=(-BAND_NONE, door_top),
                            band_surface=frame)
            grid.surface[sl] = leaf
        doors.append(_door_segment(axis, start, wall, o0, o0 + w))
        is_open.append(tree)
    connected = len({find(i) for i in range(len(rooms))}) == 1
    return doors, is_open, openings, connected


def _entrance(rng, grid: _Grid, surf: _Surfaces, rooms, corridor, wall, door_top, doors, is_open):
    """A closed entrance door in the outer wall of the corridor (or the first room)."""
    H, W = grid.top.shape
    w = int(round(rng.uniform(0.8, 1.0) / CELL_M))
    order = [max(corridor, 0)] + [i for i in range(len(rooms)) if i != max(corridor, 0)]
    sides = [(axis, start, lo, hi) for r0, c0, r1, c1 in (rooms[i] for i in order)
             for axis, start, lo, hi, touches in ((1, 0, r0, r1, c0 == wall), (1, W - wall, r0, r1, c1 == W - wall),
                                                  (0, 0, c0, c1, r0 == wall), (0, H - wall, c0, c1, r1 == H - wall))
             if touches]
    for axis, start, lo, hi in sides:
        if hi - lo >= w + 8:
            o0 = int(rng.integers(lo + 3, hi - 3 - w + 1))
            d = len(doors)
            frame = surf.add(SurfaceKind.DOOR_FRAME, _colour(rng, "frame"), door=d)
            leaf = surf.add(SurfaceKind.DOOR_CLOSED, _colour(rng, "door"), door=d, band=(-BAND_NONE, door_top),
                            band_surface=frame)
            for jamb in (o0 - 1, o0 + w):
                grid.surface[_wall_slab(axis, start, wall, jamb, jamb + 1)] = frame
            grid.surface[_wall_slab(axis, start, wall, o0, o0 + w)] = leaf
            doors.append(_door_segment(axis, start, wall, o0, o0 + w))
            is_open.append(False)
            return


def _reachable(top: np.ndarray, bottom: np.ndarray, probes: list[tuple[int, int]]) -> bool:
    """True when every probe cell lies in one connected component of the robot's free space."""
    free = (top <= 0) | (bottom >= 1.8)
    clear = ndimage.distance_transform_edt(free) > ROBOT_RADIUS_CELLS
    labels, _ = ndimage.label(clear, structure=np.ones((3, 3)))
    ids = {int(labels[r, c]) for r, c in probes}
    return len(ids) == 1 and 0 not in ids


def _rect_free(grid: _Grid, keepout: np.ndarray, r0, c0, r1, c1) -> bool:
    H, W = grid.top.shape
    if r0 < 0 or c0 < 0 or r1 > H or c1 > W or r1 <= r0 or c1 <= c0:
        return False
    g = (slice(max(r0 - 2, 0), r1 + 2), slice(max(c0 - 2, 0), c1 + 2))  # a 10 cm gap between pieces
    return not (keepout[r0:r1, c0:c1].any() or (grid.top[r0:r1, c0:c1] > 0).any() or grid.furniture[g].any())


def _furnish_room(rng, grid, surf, room, keepout, clutter, probes):
    """Adds furniture to one room up to ``0.4 * clutter`` of its floor; keeps every probe reachable."""
    r0, c0, r1, c1 = room
    target = 0.4 * clutter * (r1 - r0) * (c1 - c0)
    placed, area = [], 0
    names = list(_FURNITURE)
    if rng.random() < 0.35 * min(1.0, clutter * 2):           # a passage between two tall shelves
        names_first = ["passage"]
    else:
        names_first = []
    for attempt in range(80):
        if area >= target:
            break
        name = names_first.pop() if names_first else names[rng.integers(len(names))]
        rects = _propose(rng, name, room)
        if rects is None or not all(_rect_free(grid, keepout, *rc[:4]) for rc in rects):
            continue
        saved = [(grid.top[rc[0]:rc[2], rc[1]:rc[3]].copy(), grid.surface[rc[0]:rc[2], rc[1]:rc[3]].copy()) for rc in rects]
        for rr0, cc0, rr1, cc1, height, kind, palette in rects:
            sid = surf.add(kind, _colour(rng, palette, 0.08))
            grid.top[rr0:rr1, cc0:cc1] = height
            grid.bottom[rr0:rr1, cc0:cc1] = 0.0
            grid.surface[rr0:rr1, cc0:cc1] = sid
            grid.furniture[rr0:rr1, cc0:cc1] = True
        if not _reachable(grid.top, grid.bottom, probes):
            for rc, (t, s) in zip(rects, saved):
                grid.top[rc[0]:rc[2], rc[1]:rc[3]], grid.surface[rc[0]:rc[2], rc[1]:rc[3]] = t, s
                grid.furniture[rc[0]:rc[2], rc[1]:rc[3]] = False
            continue
        placed += rects
        area += sum((rc[2] - rc[0]) * (rc[3] - rc[1]) for rc in rects)
    return placed


def _propose(rng, name, room):
    """One or two footprint rectangles (r0, c0, r1, c1, height, kind, palette) inside ``room``."""
    r0, c0, r1, c1 = room
    if name == "passage":
        depth, length = int(rng.uniform(0.35, 0.45) / CELL_M), int(rng.uniform(1.0, 1.5) / CELL_M)
        gap = int(rng.uniform(0.75, 1.0) / CELL_M)
        h = rng.uniform(1.9, 2.2)
        span = 2 * depth + gap
        if c1 - c0 < span + 4 or r1 - r0 < length + 20:
            return None
        cs = int(rng.integers(c0 + 1, c1 - span))
        top_side = rng.random() < 0.5
        rs = r0 if top_side else r1 - length
        return [(rs, cs, rs + length, cs + depth, h, SurfaceKind.FURNITURE, "wood"),
                (rs, cs + depth + gap, rs + length, cs + span, h, SurfaceKind.FURNITURE, "wood")]
    (d0, d1), (l0, l1), (h0, h1), wall, kind, palette = _FURNITURE[name]
    depth, length = int(rng.uniform(d0, d1) / CELL_M), int(rng.uniform(l0, l1) / CELL_M)
    h = float(rng.uniform(h0, h1))
    if wall:
        side = int(rng.integers(4))
        if side < 2:   # against the top / bottom wall: footprint depth along rows
            if c1 - c0 < length + 1 or r1 - r0 < depth + 1:
                return None
            cs = int(rng.integers(c0, c1 - length + 1))
            rs = r0 if side == 0 else r1 - depth
            return [(rs, cs, rs + depth, cs + length, h, kind, palette)]
        if r1 - r0 < length + 1 or c1 - c0 < depth + 1:
            return None
        rs = int(rng.integers(r0, r1 - length + 1))
        cs = c0 if side == 2 else c1 - depth
        return [(rs, cs, rs + length, cs + depth, h, kind, palette)]
    if rng.random() < 0.5:
        depth, length = length, depth
    if r1 - r0 < depth + 20 or c1 - c0 < length + 20:
        return None
    rs = int(rng.integers(r0 + 10, r1 - depth - 10 + 1))
    cs = int(rng.integers(c0 + 10, c1 - length - 10 + 1))
    return [(rs, cs, rs + depth, cs + length, h, kind, palette)]


def _paint_wall_faces(rng, grid: _Grid, surf: _Surfaces, rooms, wall_sid: int, per_room: bool):
    """Gives each room's inner wall face its own colour (sometimes), leaving door frames alone."""
    if not per_room:
        return
    for r0, c0, r1, c1 in rooms:
        sid = surf.add(SurfaceKind.WALL, _colour(rng, "wall", 0.04))
        ring = np.zeros(grid.top.shape, bool)
        ring[r0 - 1:r1 + 1, c0 - 1:c1 + 1] = True
        ring[r0:r1, c0:c1] = False
        grid.surface[ring & (grid.surface == wall_sid)] = sid


def _wall_distractors(rng, grid: _Grid, surf: _Surfaces, rooms, keepout, door_top):
    """Door-like hard negatives set in walls: dark panels (inner walls) and windows (outer walls)."""
    H, W = grid.top.shape
    for r0, c0, r1, c1 in rooms:
        for _ in range(int(rng.integers(0, 3))):
            side = int(rng.integers(4))
            line = [(r0 - 1, slice(c0, c1)), (r1, slice(c0, c1)), (slice(r0, r1), c0 - 1), (slice(r0, r1), c1)][side]
            n = (c1 - c0) if side < 2 else (r1 - r0)
            w = int(rng.uniform(0.8, 1.2) / CELL_M)
            if n < w + 10:
                continue
            o = int(rng.integers(3, n - w - 3))
            idx = line[0] if side < 2 else line[1]
            outer = idx in (0, H - 1, W - 1) or (side < 2 and idx < 4) or (side >= 2 and idx < 4) or \
                (side < 2 and idx >= H - 4) or (side >= 2 and idx >= W - 4)
            seg = (line[0], slice(c0 + o, c0 + o + w)) if side < 2 else (slice(r0 + o, r0 + o + w), line[1])
            behind = grid.surface[seg]
            if (grid.top[seg] < grid.ceiling).any() or keepout[seg].any() or len(np.unique(behind)) != 1:
                continue
            if outer and rng.random() < 0.7:
                sid = surf.add(SurfaceKind.DISTRACTOR, _colour(rng, "window", 0.04),
                               band=(float(rng.uniform(0.8, 1.0)), float(rng.uniform(1.9, 2.2))), band_surface=int(behind[0]))
            else:
                sid = surf.add(SurfaceKind.DISTRACTOR, _colour(rng, "door", 0.05),
                               band=(-BAND_NONE, door_top + float(rng.uniform(-0.1, 0.05))), band_surface=int(behind[0]))
            grid.surface[seg] = sid


def _ground_truth(grid: _Grid, rooms) -> np.ndarray:
    """int32[H, W]: room id of every robot-passable cell (openings: the nearest room's id)."""
    room = np.zeros(grid.top.shape, np.int32)
    for i, (r0, c0, r1, c1) in enumerate(rooms):
        room[r0:r1, c0:c1] = i + 1
    free = (grid.top <= 0) | (grid.bottom >= 1.8)
    _, (ir, ic) = ndimage.distance_transform_edt(room == 0, return_indices=True)
    return np.where(free, room[ir, ic], 0).astype(np.int32)


def generate(seed: int, kind: str = "apartment", clutter: float = 0.3) -> Scene:
    """One procedural scene. ``kind``: "apartment" (40-120 m2, 3-9 rooms) or "office" (80-250 m2,
    5-12 rooms); ``clutter`` in [0, 1]: furniture up to ``0.4 * clutter`` of each room's floor.
    The same (seed, kind, clutter) gives identical arrays."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if not 0.0 <= clutter <= 1.0:
        raise ValueError(f"clutter must be in [0, 1], got {clutter}")
    rng = np.random.default_rng([int(seed), KINDS.index(kind)])
    for _ in range(20):   # a layout whose shared walls cannot join every room is drawn again
        scene = _try_generate(rng, kind, clutter)
        if scene is not None:
            return scene
    raise RuntimeError(f"no connected layout for seed {seed} ({kind})")


def _try_generate(rng, kind: str, clutter: float) -> Scene | None:
    area = rng.uniform(40, 120) if kind == "apartment" else rng.uniform(80, 250)
    aspect = rng.uniform(1.0, 1.8)
    wall = int(rng.integers(2, 4))
    W = int(np.sqrt(area * aspect) / CELL_M) + 2 * wall
    H = int(area / (np.sqrt(area * aspect)) / CELL_M) + 2 * wall
    n_rooms = int(np.clip(round(area / rng.uniform(10, 16)), 3, 9 if kind == "apartment" else 12))
    ceiling = float(rng.uniform(2.5, 2.8))
    door_top = float(rng.uniform(2.0, 2.1))
    surf = _Surfaces()
    wall_rgb = _colour(rng, "wall", 0.03)
    wall_sid = surf.add(SurfaceKind.WALL, wall_rgb)
    grid = _Grid(top=np.full((H, W), ceiling, np.float32), bottom=np.zeros((H, W), np.float32),
                 surface=np.full((H, W), wall_sid, np.int32), ceiling=ceiling, furniture=np.zeros((H, W), bool))
    rooms, corridor = _layout(rng, kind, H, W, wall, n_rooms)
    floor = np.zeros((H, W), np.int32)
    for r0, c0, r1, c1 in rooms:
        grid.top[r0:r1, c0:c1] = 0.0
        grid.surface[r0:r1, c0:c1] = NO_SURFACE
    walls = _shared_walls(rooms, wall, int(1.2 / CELL_M))
    _paint_wall_faces(rng, grid, surf, rooms, wall_sid, per_room=rng.random() < 0.5)
    doors, is_open, openings, connected = _place_doors(rng, grid, surf, rooms, walls, corridor, wall, door_top, kind,
                                                       wall_rgb)
    if not connected:
        return None
    _entrance(rng, grid, surf, rooms, corridor, wall, door_top, doors, is_open)
    room = _ground_truth(grid, rooms)
    for i in range(len(rooms)):
        floor[room == i + 1] = surf.add(SurfaceKind.FLOOR, _colour(rng, "floor", 0.05))
    floor[floor == 0] = floor[room > 0][0]
    keepout = ndimage.binary_dilation(openings, iterations=int(0.9 / CELL_M))
    probes = _probes(rooms, doors, is_open)
    _wall_distractors(rng, grid, surf, rooms, keepout | ndimage.binary_dilation(grid.surface != wall_sid, iterations=2)
                      & (grid.top >= ceiling), door_top)
    for rect in rooms:
        _furnish_room(rng, grid, surf, rect, keepout, clutter, probes)
    room = _ground_truth(grid, rooms)
    D = len(doors)
    scene = Scene(
        top_m=grid.top, bottom_m=grid.bottom, surface=grid.surface, floor_surface=floor, room=room,
        valid=np.ones((H, W), bool), surface_kind=np.asarray(surf.kind, np.int32),
        surface_rgb=np.asarray(surf.rgb, np.float32), surface_door=np.asarray(surf.door, np.int32),
        band_m=np.asarray(surf.band, np.float32), band_surface=np.asarray(surf.band_surface, np.int32),
        doors=np.asarray(doors, np.float32).reshape(D, 4), door_open=np.asarray(is_open, bool),
        door_valid=np.ones(D, bool), ceiling_m=np.float32(ceiling),
        style=np.asarray([rng.uniform(0.04, 0.2), rng.uniform(0.01, 0.04), rng.uniform(0.03, 0.12)], np.float32),
        origin_m=np.zeros(2, np.float32))
    validate_scene(scene)
    return scene


def _probes(rooms, doors, is_open) -> list[tuple[int, int]]:
    """Cells that must stay mutually reachable: each room's centre area and each open door's centre."""
    probes = [(int((d[0] + d[2]) / 2), int((d[1] + d[3]) / 2)) for d, o in zip(doors, is_open) if o]
    return probes + [((r0 + r1) // 2, (c0 + c1) // 2) for r0, c0, r1, c1 in rooms]
