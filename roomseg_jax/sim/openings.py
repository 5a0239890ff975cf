"""Door openings from a map's geometry alone: the ground-truth-free world's frames (issue 41).

The ground-truth world (``maps_io.extrude`` with ``frames="gt"``) frames every narrow opening that a
ground-truth boundary crosses, so the robot sees frames exactly at the true room boundaries. This
world frames what a builder would: gaps of ``OPENING_M`` = 0.6-1.3 m in a thin wall, found from the
free mask only (:func:`find_openings` never sees a room label).

An opening, scanned along rows and along columns: a run of 12-26 free cells whose two ends are wall
ends, i.e. each end cell is a wall that continues along the run's line for at least ``STUB_M`` and
has free space ``SIDE_M`` away on both sides across the line (a thin wall, not a corridor's side
wall), and the run has free space on both sides too (rooms on both sides of the wall). The runs of
one gap (its rows through the wall's thickness) form one opening. Each opening gets a frame with
probability ``FRAME_SHARE`` and, framed, an open door leaf with probability ``LEAF_SHARE``: a
one-cell obstacle line from one jamb into one side, hinged there, as long as the opening is wide.
Axis-aligned walls only (a slanted wall's gaps get no frame). Seeded: the same (free, seed) -> the
same openings, frames and leaves.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from roomseg_jax.sim.grid import CELL_M

__all__ = ["OPENING_M", "find_openings", "framed_openings", "door_leaves"]

OPENING_M = (0.6, 1.3)     # free width between the two wall ends
STUB_M = 0.2               # a wall end continues at least this far along the wall
SIDE_M = 0.4               # free space this far across the wall, on both sides
FRAME_SHARE = 0.85         # openings that get a frame (some doorways are bare)
LEAF_SHARE = 0.3           # framed openings with an open door leaf
_EIGHT = np.ones((3, 3), bool)


def _runs(line: np.ndarray):
    """(start, stop) of each run of True in a 1-D bool array."""
    d = np.diff(np.concatenate([[0], line.astype(np.int8), [0]]))
    return zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))


def _gap_cells(free: np.ndarray) -> np.ndarray:
    """bool[H, W]: cells of row runs (of ``free``'s rows) that are gaps between two thin-wall ends."""
    H, W = free.shape
    lo, hi = (int(round(m / CELL_M)) for m in OPENING_M)
    stub, side = int(round(STUB_M / CELL_M)), int(round(SIDE_M / CELL_M))
    wall = ~free
    out = np.zeros_like(free)
    for r in range(side, H - side):
        for a, b in _runs(free[r]):
            if not lo <= b - a <= hi or a - stub < 0 or b + stub > W:
                continue
            ends_are_walls = wall[r, a - stub:a].all() and wall[r, b:b + stub].all()
            thin = all(free[r - side, c] and free[r + side, c] for c in (a - 1, b))
            open_sides = free[r - side, a:b].mean() > 0.8 and free[r + side, a:b].mean() > 0.8
            if ends_are_walls and thin and open_sides:
                out[r, a:b] = True
    return out


def find_openings(free):
    """free bool[H, W] -> list of (cells bool[H, W], jambs bool[H, W], [ra, ca, rb, cb]): each gap's
    free cells, the wall cells beside them, and its two end points in cells (row, col; the middle
    run's ends), the format of ``maps_io``'s ground-truth cuts. Sorted by position."""
    free = np.asarray(free, bool)
    if free.ndim != 2:
        raise ValueError(f"openings: expected a 2-D free mask, got shape {free.shape}")
    found = []
    for transpose in (False, True):
        f = free.T if transpose else free
        gaps, n = ndimage.label(_gap_cells(f), _EIGHT)
        for i, sl in enumerate(ndimage.find_objects(gaps), start=1):
            cells = gaps == i
            rows = np.flatnonzero(cells.any(1))
            mid = rows[len(rows) // 2]
            cols = np.flatnonzero(cells[mid])
            ends = [mid + 0.5, cols[0], mid + 0.5, cols[-1] + 1.0]
            jambs = ndimage.binary_dilation(cells, _EIGHT, iterations=2) & ~f
            if transpose:
                cells, jambs, ends = cells.T, jambs.T, [ends[1], ends[0], ends[3], ends[2]]
            found.append((cells, jambs, [float(e) for e in ends]))
    found.sort(key=lambda o: (o[2][0], o[2][1]))
    return found


def framed_openings(free, seed: int = 0):
    """The openings of :func:`find_openings` that get a frame (``FRAME_SHARE``, seeded)."""
    rng = np.random.default_rng([int(seed), 41])
    openings = find_openings(free)
    keep = rng.random(len(openings)) < FRAME_SHARE
    return [o for o, k in zip(openings, keep) if k]


def door_leaves(free, openings, seed: int = 0) -> np.ndarray:
    """bool[H, W]: open door leaves of ``openings`` (``LEAF_SHARE`` of them, seeded), free cells only.
    A leaf stands at one jamb, across the wall, into one side, as long as the opening is wide."""
    free = np.asarray(free, bool)
    rng = np.random.default_rng([int(seed), 42])
    out = np.zeros_like(free)
    H, W = free.shape
    for _, _, (ra, ca, rb, cb) in openings:
        if rng.random() >= LEAF_SHARE:
            continue
        hinge = np.array([ra, ca]) if rng.random() < 0.5 else np.array([rb, cb])
        along = np.array([rb - ra, cb - ca])
        width = np.hypot(*along)
        across = np.array([-along[1], along[0]]) / width * rng.choice([-1, 1])
        inward = (np.array([ra + rb, ca + cb]) / 2 - hinge) / width   # one cell off the jamb
        for k in range(int(width)):
            r, c = np.floor(hinge + inward + across * (k + 1)).astype(int)
            if 0 <= r < H and 0 <= c < W and free[r, c]:
                out[r, c] = True
    return out
