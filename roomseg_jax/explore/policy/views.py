"""A room's last look: the reachable cell from which the most never-observed floor of the room is
in view (a next-best-view goal), asked for before the room is closed.

Why: the frontier rules see only unseen space that the wavefront's open space touches, and
``frontiers.hiding_rim`` only what lies past the region's open rim. A pocket of floor behind furniture
whose one opening is narrower than the robot (a slit between two blocks, a strip between a block and
a wall) is closed by the wavefront's one-cell margin, so the room closed with it unseen, though a
scan from the right spot looks through the opening (issue 19; docs/DECISIONS.md 5.8).

The model is the map builder's free-space carving (``kernels/projection.py``): a 360-degree scan
carves every cell along a ray up to the first obstacle within the sensor's range. Here rays are cast
on the robot's map with its obstacles and the known doors' walls blocking and never-observed cells
transparent (the optimistic guess), from the cells of the room the robot can drive to, on a lattice
(every ``spacing``-th row and column); a candidate's gain is the number of distinct *target* cells
its rays pass. Targets: never-observed cells that are no obstacle, within ``pad`` cells of the
room's box (the policy passes the sensor's range), in an 8-connected pocket of such cells (doors'
walls and obstacles blocking) that borders floor seen free and holds ``min_cells`` to ``max_cells``
cells: the unseen inside of a furniture block borders no seen floor, and the unexplored rest of the
building, reached through a gap or round an outer wall, is no pocket (the frontier rules explore it).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy import ndimage

from roomseg_jax.morphology import cells

_EIGHT = np.ones((3, 3), bool)


def unseen_targets(region: np.ndarray, blocked: np.ndarray, explored: np.ndarray, min_cells: int,
                   pad: int, max_cells: int | None = None) -> tuple[np.ndarray, tuple[slice, slice]]:
    """(target bool[h, w], window): the never-observed cells a view may reveal, on the window of the
    room's box (``region`` bool[H, W] grown by ``pad`` cells). ``blocked`` bool[H, W]: obstacles and
    the known doors' walls; ``explored`` bool[H, W]: cells observed at all. A target belongs to an
    8-connected pocket of unseen, unblocked cells of at least ``min_cells`` cells that touches a cell
    seen free (a pocket no seen floor borders is the inside of furniture, not a room's floor) and, with
    ``max_cells``, holds at most that many cells within the window (more is the unexplored rest of the
    building, reached through a gap or round an outer wall, which the frontier rules explore). The
    arrays must end at the map's edge: unknown cells padded beyond it would join a pocket there."""
    rc = cells(region)
    if len(rc) == 0:
        return np.zeros((0, 0), bool), (slice(0, 0), slice(0, 0))
    lo = np.maximum(rc.min(0) - pad, 0)
    hi = np.minimum(rc.max(0) + pad + 1, region.shape)
    win = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
    unseen = ~explored[win] & ~blocked[win]
    seen_free = explored[win] & ~blocked[win]
    lab, n = ndimage.label(unseen, structure=_EIGHT)
    if n == 0:
        return unseen, win
    size = np.bincount(lab.ravel(), minlength=n + 1)
    borders = np.zeros(n + 1, bool)
    borders[np.unique(lab[ndimage.binary_dilation(seen_free, _EIGHT) & unseen])] = True
    keep = (size >= min_cells) & borders
    if max_cells is not None:
        keep &= size <= max_cells
    keep[0] = False
    return keep[lab], win


@functools.lru_cache(maxsize=8)
def _ray_offsets(range_cells: float, n_rays: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) int64[A, S] cell offsets from a view cell of every ray's samples (``floor(0.5 + t
    (sin a, cos a))``, ``t = step, 2 step, ... <= range_cells``), a cell repeated along a ray dropped
    and each ray padded with its last cell (a repeat changes no count)."""
    a = np.arange(n_rays) * (2.0 * np.pi / n_rays)
    t = np.arange(1, int(range_cells / step) + 1) * step
    dr = np.floor(0.5 + np.sin(a)[:, None] * t).astype(np.int64)
    dc = np.floor(0.5 + np.cos(a)[:, None] * t).astype(np.int64)
    new = np.ones(dr.shape, bool)
    new[:, 1:] = (dr[:, 1:] != dr[:, :-1]) | (dc[:, 1:] != dc[:, :-1])
    n = new.sum(1)
    out_r = np.repeat(dr[np.arange(n_rays), t.size - 1][:, None], n.max(), 1)
    out_c = np.repeat(dc[np.arange(n_rays), t.size - 1][:, None], n.max(), 1)
    rows, pos = np.nonzero(new)
    k = np.arange(len(rows)) - np.searchsorted(rows, rows)   # rank of each kept sample in its ray
    out_r[rows, k], out_c[rows, k] = dr[rows, pos], dc[rows, pos]
    return out_r, out_c


def visible_counts(blocked: np.ndarray, target: np.ndarray, views: np.ndarray, range_cells: float,
                   n_rays: int, step: float = 0.5) -> np.ndarray:
    """int64[K]: for each view cell ``views`` int[K, 2] (row, col), how many distinct ``target``
    cells bool[h, w] lie on its ``n_rays`` rays (evenly spaced over 360 degrees, sampled every
    ``step`` cells from the cell's centre out to ``range_cells``) before a ray's first ``blocked``
    cell (bool[h, w]) or the window's edge."""
    views = np.asarray(views, np.int64).reshape(-1, 2)
    k = len(views)
    if k == 0 or not target.any():
        return np.zeros(k, np.int64)
    dr, dc = _ray_offsets(float(range_cells), int(n_rays), float(step))
    # pad by the rays' reach with blocked cells: the window's edge stops a ray, no bounds tests
    p = int(max(np.abs(dr).max(), np.abs(dc).max())) + 1
    stop = np.pad(blocked, p, constant_values=True).ravel()
    goal = np.pad(target, p, constant_values=False).ravel()
    w = target.shape[1] + 2 * p
    off = (dr * w + dc)[None]                                         # [1, A, S]
    counts = np.zeros(k, np.int64)
    for i in range(0, k, 64):   # chunks of views: [64, A, S] samples at most
        v = views[i:i + 64]
        flat = ((v[:, 0] + p) * w + v[:, 1] + p)[:, None, None] + off
        open_ = ~np.logical_or.accumulate(stop[flat], axis=2)
        hit = (open_ & goal[flat]).reshape(len(v), -1)
        j = np.nonzero(hit)[0]
        pairs = np.unique(j * stop.size + flat.reshape(len(v), -1)[hit])
        counts[i:i + len(v)] = np.bincount(pairs // stop.size, minlength=len(v))
    return counts


def view_goal(region: np.ndarray, blocked: np.ndarray, explored: np.ndarray, reach: np.ndarray,
              robot_rc: np.ndarray, *, min_cells: int, range_cells: float, n_rays: int, spacing: int,
              pad: int, near_share: float, max_cells: int | None = None,
              max_views: int = 256) -> tuple[np.ndarray, int] | None:
    """(cell float[2] (row, col) at the cell centre, its gain in cells) or None: the view cell for a
    room's last look. ``reach`` bool[H, W]: the cells of ``region`` the robot can drive to (blacklisted
    ones removed). Among the lattice cells of ``reach`` whose gain is at least ``near_share`` of the
    best gain, the one nearest the robot (straight line); None when no gain reaches ``min_cells``.
    Over ``max_views`` lattice cells (a large room), the lattice is coarsened to about that many and
    the fine lattice added around the coarse lattice's best cell: the cost stays bounded."""
    target, win = unseen_targets(region, blocked, explored, min_cells, pad, max_cells)
    if not target.any():
        return None
    lo = np.array([win[0].start, win[1].start])
    # a candidate farther than the range from every target cell sees none: no rays for it
    able = reach[win] & (ndimage.distance_transform_edt(~target) <= range_cells)
    cand = cells(able & _lattice(able.shape, spacing))
    if len(cand) == 0:
        return None
    # a furniture top seen in patches blocks the carving whole, not only at the cells its points hit
    # (closed with unblocked cells around the window, as on a map padded beyond it)
    b = blocked[win]
    b = ndimage.binary_closing(np.pad(b, 2), _EIGHT)[2:-2, 2:-2] | b
    coarse = int(np.ceil(np.sqrt(len(cand) / max_views)))
    if coarse > 1:   # a large room: a coarser lattice first, then the fine one around its best cell
        m = spacing * coarse
        sparse = _lattice(able.shape, m)             # a sub-lattice of the fine one
        cand = cells(able & sparse)
        gain = visible_counts(b, target, cand, range_cells, n_rays)
        r, c = cand[int(np.argmax(gain))]
        box = np.zeros(able.shape, bool)
        box[max(r - m, 0):r + m + 1, max(c - m, 0):c + m + 1] = True
        fine = cells(able & box & _lattice(able.shape, spacing) & ~sparse)
        cand = np.concatenate([cand, fine])
        gain = np.concatenate([gain, visible_counts(b, target, fine, range_cells, n_rays)])
    else:
        gain = visible_counts(b, target, cand, range_cells, n_rays)
    best = int(gain.max())
    if best < min_cells:
        return None
    good = np.nonzero(gain >= near_share * best)[0]
    i = good[int(np.argmin(np.hypot(*(cand[good] + lo + 0.5 - np.asarray(robot_rc, np.float64)).T)))]
    return (cand[i] + lo).astype(np.float64) + 0.5, int(gain[i])


def _lattice(shape: tuple[int, int], spacing: int) -> np.ndarray:
    """bool[shape]: every ``spacing``-th row and column from the window's corner (the same map, the
    same lattice)."""
    lattice = np.zeros(shape, bool)
    lattice[::spacing, ::spacing] = True
    return lattice
