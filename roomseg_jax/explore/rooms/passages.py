"""Passages: room boundaries without a door, cut where free space narrows between two wall ends.

A door-only topology cannot split an open-plan pair of rooms, a corridor section or an open cubicle
front. A *passage* is a straight cut across a narrowing of free space on the wall-only map (the
upper band of the views, which furniture does not reach), after the idea of ipa's Voronoi
segmenter (critical points of the medial axis), run on one region at a time:

1. the medial axis of the region's free space with its clearance ``dt`` (cells to the nearest wall);
2. candidate cuts at medial-axis points where the clearance is a local minimum along the axis
   (within ``axis_window_cells``), between ``min_passage_width_m`` and ``max_passage_width_m`` wide: the cut joins the
   nearest wall cell and the wall cell most nearly opposite it;
3. a candidate is kept where, within ``reach_m`` of the cut, the wider side's inscribed circle is
   ``1 / max_ratio`` times wider than the cut (clearly narrower than the room beyond it) and the
   other side's at least ``min_side_ratio`` x the cut width (a room or a corridor, not a niche);
4. kept candidates are cut, clearest narrowing first, where each splits its current segment into
   two parts of at least ``min_area_m2``.

``split_region`` gives the labels of one region; ``segment`` runs it on every 8-connected
component of a complete map (``roomseg segment --method passages``); ``room_split`` turns the cuts
into the topology's nodes and passage edges, online and on the final map. Geometry in cells.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
from scipy import ndimage

from roomseg_jax.config import PassageParams
from roomseg_jax.explore.rooms.narrowness import narrowness
from roomseg_jax.morphology import cells as grid_cells, dilate_square, draw_segment
from roomseg_jax.sim.scene import CELL_M

_EIGHT = np.ones((3, 3), bool)
_SLIVER_CELLS = 50   # components this small that a cut line leaves are part of the line


@dataclasses.dataclass(frozen=True)
class Passage:
    """One cut: end points ``p``, ``q`` float[2] (row, col) cells on the walls, ``width_m``."""

    p: np.ndarray
    q: np.ndarray
    width_m: float

    @property
    def ends(self) -> np.ndarray:
        return np.stack([self.p, self.q]).astype(np.float64)

    def shifted(self, off: np.ndarray) -> "Passage":
        """The same cut ``off`` float[2] cells away (a window's frame to the map's, or back)."""
        return Passage(self.p + off, self.q + off, self.width_m)


def _skeleton(mask: np.ndarray) -> np.ndarray:
    from skimage.morphology import skeletonize
    return skeletonize(mask)


def _cut_through(free: np.ndarray, s: np.ndarray, d: float, nearest: np.ndarray) -> np.ndarray | None:
    """The wall cell most nearly opposite ``nearest`` across the axis point ``s`` (within the
    clearance ``d`` + 2 cells), or None where no wall lies across (not a narrowing between walls)."""
    h, w = free.shape
    r, c = int(s[0]), int(s[1])
    rad = int(np.ceil(d + 2))
    r0, r1, c0, c1 = max(r - rad, 0), min(r + rad + 1, h), max(c - rad, 0), min(c + rad + 1, w)
    walls = grid_cells(~free[r0:r1, c0:c1]) + [r0, c0]
    if len(walls) == 0:
        return None
    v = walls - s
    dist = np.hypot(v[:, 0], v[:, 1])
    ok = (dist <= d + 2) & (dist > 0)
    if not ok.any():
        return None
    u = (nearest - s) / max(np.hypot(*(nearest - s)), 1e-9)
    cos = (v[ok] @ u) / dist[ok]
    return walls[ok][int(np.argmin(cos))].astype(np.float64) if cos.min() <= -0.7 else None


def candidates(free: np.ndarray, params: PassageParams = PassageParams(),
               edt: tuple[np.ndarray, np.ndarray] | None = None,
               memo: dict | None = None) -> list[tuple[float, Passage]]:
    """(narrowness, Passage) of every narrowing of ``free`` bool[H, W] that passes the local tests;
    narrowness = the cut width over each side's inscribed diameter near the cut, summed (smaller:
    clearer). ``edt``: ``ndimage.distance_transform_edt(free, return_indices=True)`` if the caller
    has it; ``memo``: see ``narrowness.local_radii``."""
    dt, (ir, ic) = edt if edt is not None else ndimage.distance_transform_edt(free, return_indices=True)
    lo, hi = params.min_passage_width_m / CELL_M, params.max_passage_width_m / CELL_M
    skel = _skeleton(free) & (2 * dt >= lo) & (2 * dt <= hi)
    if not skel.any():
        return []
    big = np.where(skel, dt, np.inf)
    low = ndimage.minimum_filter(big, size=2 * params.axis_window_cells + 1, mode="constant", cval=np.inf)
    pts = grid_cells(skel & (dt <= low + 0.5))
    pts = pts[np.argsort(dt[pts[:, 0], pts[:, 1]], kind="stable")]
    taken = np.zeros(free.shape, bool)   # non-maximum suppression along the axis
    out = []
    for r, c in pts:
        if taken[r, c]:
            continue
        d = float(dt[r, c])
        k = params.axis_window_cells
        taken[max(r - k, 0):r + k + 1, max(c - k, 0):c + k + 1] = True
        s = np.array([r, c], np.float64)
        p = np.array([ir[r, c], ic[r, c]], np.float64)
        q = _cut_through(free, s, d, p)
        if q is None:
            continue
        width = float(np.hypot(*(q - p)))
        if not lo <= width <= hi:
            continue
        pas = Passage(p + 0.5, q + 0.5, width * CELL_M)
        score = narrowness(free, dt, pas, params, memo)
        if score is not None:
            out.append((score, pas))
    return out


def segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean distance (cells) from point ``x`` float[2] to the segment a-b."""
    v = b - a
    t = np.clip(((x - a) @ v) / max(v @ v, 1e-9), 0.0, 1.0)
    return float(np.hypot(*(x - (a + t * v))))


def _partition_tip(f: np.ndarray, r: int, c: int, side: int) -> bool:
    """Whether wall cell (r, c) of ``f`` is the free end of a thin partition that runs along row r
    (across the column line through it) for at least ``2 * side`` cells and stops at c: the front
    edge of an open bay. Thin past its first ``side`` cells: a hook or frame at the tip may be thick."""
    n_cols = f.shape[1]
    for step in (1, -1):
        beyond, run = c - step, c + step * np.arange(2 * side)
        if not 0 <= beyond < n_cols or run.min() < 0 or run.max() >= n_cols or not f[r, beyond]:
            continue
        if f[r, run].any():
            continue
        # thin: free cells within ``side`` rows on both sides, past the tip's own hook or frame
        up, down = f[max(r - side, 0):r, run[side:]], f[r + 1:r + 1 + side, run[side:]]
        if up.size and down.size and up.any(0).all() and down.any(0).all():
            return True
    return False


def _gap_runs(f: np.ndarray, lo: float, hi: float, stub: int, side: int):
    """The free runs [a, b) of ``lo``..``hi`` cells in the columns ``side`` .. W - side - 1 of ``f``
    bool[H, W] with a wall cell before and after them, and whether a thin wall stub ends each:
    (col, a, b, top, bottom) int / bool arrays in column-then-row order. A stub is ``stub`` wall
    cells of the column beyond the run, each with free space within ``side`` cells on both sides
    along its row (a partition's end, not the side of a corridor)."""
    n_rows, n_cols = f.shape
    wall = np.concatenate([np.ones((1, n_cols), np.int8), (~f).astype(np.int8), np.ones((1, n_cols), np.int8)])
    d = np.diff(wall, axis=0).T                     # [W, H + 1]: column-major order below
    cs, a = np.nonzero(d == -1)                     # free runs start (a wall above) ...
    _, b = np.nonzero(d == 1)                       # ... and end, paired in the same order
    keep = (cs >= side) & (cs < n_cols - side) & (b - a >= lo) & (b - a <= hi) & (a >= 1) & (b < n_rows)
    cs, a, b = cs[keep], a[keep], b[keep]
    run = np.concatenate([np.zeros((n_rows, 1), np.int64), np.cumsum(f, axis=1)], axis=1)
    col = np.arange(side, n_cols - side)
    sided = np.zeros(f.shape, bool)
    sided[:, col] = ((run[:, col] - run[:, col - side] > 0) & (run[:, col + 1 + side] - run[:, col + 1] > 0)
                     & ~f[:, col])
    g = np.concatenate([np.zeros((1, n_cols), np.int64), np.cumsum(sided, axis=0)])
    top = (a - stub >= 0) & (g[a, cs] - g[np.maximum(a - stub, 0), cs] == stub)
    bottom = (b + stub <= n_rows) & (g[np.minimum(b + stub, n_rows), cs] - g[b, cs] == stub)
    return cs, a, b, top, bottom


def _gap_cuts(found: list[tuple[int, int, int]], flip: bool) -> list[Passage]:
    """One cut per gap from ``found`` (col, a, b) free runs [a, b) of ``wall_gaps``' columns (rows of
    the map when ``flip``): a wall a few cells thick gives the same gap in neighbouring columns, and
    the middle one is kept."""
    groups: list[list] = []
    for c, a, b in sorted(found):
        g = groups[-1] if groups else None
        if g and c - g[-1][0] <= 1 and abs(a - g[-1][1]) <= 2 and abs(b - g[-1][2]) <= 2:
            g.append((c, a, b))
        else:
            groups.append([(c, a, b)])
    out = []
    for g in groups:
        c, a, b = g[len(g) // 2]
        p, q = np.array([a - 0.5, c + 0.5]), np.array([b + 0.5, c + 0.5])
        if flip:
            p, q = p[::-1].copy(), q[::-1].copy()
        out.append(Passage(p, q, float(b - a) * CELL_M))
    return out


def wall_gaps(free: np.ndarray, params: PassageParams = PassageParams()) -> list[Passage]:
    """Cuts along a wall line across its gap: 0.5-3.5 m of free space on one line (rows or columns)
    between two wall ends, each a thin wall stub on the line (a partition's end, free on both sides,
    not the side of a corridor) or, with ``wall_tips``, the end of a thin partition that meets the
    line across it (an open cubicle's front: a partition on one side, a stub on the other; never two
    tips, which facing door jambs across a corridor are). An open-plan opening leaves such ends
    without narrowing the free space much; ROSE2's idea that room boundaries line up with the
    building's walls."""
    lo, hi = params.min_passage_width_m / CELL_M, params.max_passage_width_m / CELL_M
    stub, side = params.stub_cells, params.stub_side_cells
    out = []
    for flip in (False, True):
        f = free.T if flip else free
        found = []   # (col, a, b): free run [a, b) in column col between two wall ends
        for c, a, b, top, bottom in zip(*(x.tolist() for x in _gap_runs(f, lo, hi, stub, side))):
            # or a stub at one end and a partition's tip at the other, never two tips: facing
            # door jambs across a corridor are tips
            if (top and bottom) or (params.wall_tips and (
                    (top and _partition_tip(f, b, c, side)) or (bottom and _partition_tip(f, a - 1, c, side)))):
                found.append((c, a, b))
        out += _gap_cuts(found, flip)
    return out


def _window(shape, pas: Passage, margin: int) -> tuple[slice, slice]:
    """The cells within ``margin`` of the box of segment ``pas.p``-``pas.q``, inside the map."""
    lo = np.floor(np.minimum(pas.p, pas.q)).astype(int) - margin
    hi = np.floor(np.maximum(pas.p, pas.q)).astype(int) + margin + 1
    return (slice(max(lo[0], 0), min(hi[0], shape[0])), slice(max(lo[1], 0), min(hi[1], shape[1])))


def _grown(win: tuple[slice, slice], margin: int, shape) -> tuple[slice, slice]:
    return tuple(slice(max(s.start - margin, 0), min(s.stop + margin, n)) for s, n in zip(win, shape))


def _dilated_in(mask: np.ndarray, win: tuple[slice, slice], radius: int) -> np.ndarray:
    """``dilate_square(mask, radius)[win]``, from ``mask`` within ``radius`` of the window only."""
    big = _grown(win, radius, mask.shape)
    d = dilate_square(mask[big], radius)
    return d[win[0].start - big[0].start:win[0].stop - big[0].start,
             win[1].start - big[1].start:win[1].stop - big[1].start]


def _draw(mask: np.ndarray, passage: Passage, thickness: int, origin: tuple[int, int] = (0, 0)) -> None:
    draw_segment(mask, passage.ends[0], passage.ends[1], thickness, origin)


def split_region(free: np.ndarray, params: PassageParams = PassageParams(),
                 accept: Callable[[Passage], bool] | None = None,
                 memo: dict | None = None) -> tuple[np.ndarray, list[Passage]]:
    """(int32[H, W] parts 1..N of ``free`` bool[H, W] (one region), the passages between parts).
    ``accept(passage) -> bool``, if given, vetoes candidates before any is drawn (the online split:
    ends on observed walls, ``room_split.split_current``). ``memo``: a dict kept across calls on
    the same growing region (the same answers, faster; ``narrowness.local_radii``).

    Candidates are drawn clearest first, each judged again with the cuts before it as walls; every
    kept one is drawn before any is required to separate (a loop of free space needs two cuts
    before either separates anything); then parts under ``min_area_m2`` merge into the neighbour they share the
    longest cut with, smallest first, and cuts with one part on both sides are dropped. Cut cells go
    to the nearest part."""
    free = np.asarray(free, bool)
    edt = ndimage.distance_transform_edt(free, return_indices=True)   # one transform: both uses
    dt = edt[0]
    scored = [(s, False, pas) for s, pas in candidates(free, params, edt, memo)]
    if params.wall_gaps:
        scored += [(params.gap_score, True, pas) for pas in wall_gaps(free, params)]
    if accept is not None:
        scored = [t for t in scored if accept(t[2])]
    lines = []   # (passage, its window, its line's free cells there)
    cut = np.zeros(free.shape, bool)
    free_uncut = free
    t = params.thickness
    for _, gap, pas in sorted(scored, key=lambda t: t[0]):
        # judged again with the clearer cuts as walls: a corridor beside an opening no longer sees the room
        if lines and not gap and narrowness(free_uncut, dt, pas, params, memo) is None:
            continue
        # one narrowing, one cut: the clearest; a candidate beside an accepted cut measures the same place
        if params.nms_factor > 0:
            mid = (pas.p + pas.q) / 2
            if any(segment_distance(mid, a.p, a.q) < params.nms_factor * max(a.width_m, pas.width_m) / CELL_M
                   for a, _, _ in lines):
                continue
        # the tests below on the line's window (its cells and ``t`` beyond): the whole map's answers
        win = _window(free.shape, pas, t + 2)
        line = np.zeros((win[0].stop - win[0].start, win[1].stop - win[1].start), bool)
        _draw(line, pas, t, origin=(win[0].start, win[1].start))
        free_w, cut_w = free[win], cut[win]
        if (line & cut_w & free_w).sum() > t ** 2:   # crosses an earlier, clearer cut
            continue
        near = _dilated_in(cut, win, t) if lines else cut_w
        if (line & free_w & near).sum() > 0.5 * max((line & free_w).sum(), 1):   # the same cut again, beside it
            continue
        cut[win] |= line
        free_uncut = free & ~cut
        lines.append((pas, win, line & free_w))
    parts, n = ndimage.label(free & ~cut, structure=_EIGHT)
    if n == 0:
        return parts.astype(np.int32), []
    sizes = np.bincount(parts.ravel(), minlength=n + 1).astype(float)
    sizes[0] = np.inf
    # which parts each cut line touches (its cells' 8-neighbours)
    touch = []
    for pas, win, line in lines:
        big = _grown(win, 2, free.shape)
        ring = np.zeros((big[0].stop - big[0].start, big[1].stop - big[1].start), bool)
        ring[win[0].start - big[0].start:win[0].stop - big[0].start,
             win[1].start - big[1].start:win[1].stop - big[1].start] = line
        ring = dilate_square(ring, 2)
        sub = parts[big]
        touch.append(set(np.unique(sub[ring & (sub > 0)]).tolist()))
    owner = np.arange(n + 1)   # union-find over merged parts

    def find(i):
        while owner[i] != i:
            owner[i] = owner[owner[i]]
            i = owner[i]
        return i

    min_cells = params.min_area_m2 / CELL_M ** 2
    while True:
        roots = {find(i) for i in range(1, n + 1)}
        area = {r: 0.0 for r in roots}
        for i in range(1, n + 1):
            area[find(i)] += sizes[i]
        small = sorted((a, r) for r, a in area.items() if a < min_cells)
        if not small or len(roots) == 1:
            break
        _, r = small[0]
        shared: dict[int, float] = {}
        for (pas, _, _), t in zip(lines, touch):
            rs = {find(i) for i in t}
            if r in rs:
                for o in rs - {r}:
                    shared[o] = shared.get(o, 0.0) + pas.width_m
        if not shared:   # touches no cut (an island): leave it alone
            sizes[[i for i in range(1, n + 1) if find(i) == r]] = np.inf
            continue
        owner[r] = max(shared, key=shared.get)
    merged = np.array([find(i) for i in range(n + 1)])
    merged[0] = 0
    lab = merged[parts]
    kept = []
    for (pas, _, _), t in zip(lines, touch):
        if len({find(i) for i in t}) >= 2:
            kept.append(pas)
    _, (ri, ci) = ndimage.distance_transform_edt(lab == 0, return_indices=True)
    fill = free & (lab == 0)
    lab[fill] = lab[ri[fill], ci[fill]]
    ids = np.unique(lab[lab > 0])
    remap = np.zeros(int(lab.max()) + 1, np.int32)
    remap[ids] = np.arange(1, len(ids) + 1)
    return remap[lab], kept


def segment(free: np.ndarray, resolution_m: float = CELL_M, params: PassageParams | None = None,
            min_component_m2: float = 0.5, **overrides) -> np.ndarray:
    """int32[H, W] rooms of a complete map ``free`` bool[H, W]: every 8-connected free component
    (of at least ``min_component_m2``) split at its passages; 0 = no room. ``resolution_m`` must be
    the project's cell size."""
    if abs(resolution_m - CELL_M) > 1e-9:
        raise ValueError(f"passages: the map resolution must be {CELL_M} m per cell, got {resolution_m}")
    params = dataclasses.replace(params or PassageParams(), **overrides)
    comps, n = ndimage.label(np.asarray(free, bool), structure=_EIGHT)
    out = np.zeros(comps.shape, np.int32)
    next_id = 1
    min_cells = min_component_m2 / CELL_M ** 2
    for sl, k in zip(ndimage.find_objects(comps), range(1, n + 1)):
        mask = comps[sl] == k
        if mask.sum() < min_cells:
            continue
        pad = np.pad(mask, 1)
        parts, _ = split_region(pad, params)
        parts = parts[1:-1, 1:-1]
        for j in np.unique(parts[parts > 0]):
            out[sl][parts == j] = next_id
            next_id += 1
    return out
