"""References for ``roomseg_jax.kernels.distance``: scikit-fmm, an 8-neighbour Dijkstra, test maps.

- ``fmm_distance``: scikit-fmm's fast marching (what the original planner calls), shifted to the
  kernel's convention (distance between cell centres, 0 on the sources, ``inf`` unreachable).
- ``chamfer_distance``: exact shortest paths on the 8-neighbour graph (steps 1 and sqrt2, no corner
  cutting), with ``scipy.sparse.csgraph.dijkstra``.  Its finite set is exactly the set the kernel
  must reach, and it bounds the eikonal distance: ``chamfer / 1.0824 <= eikonal <= chamfer``
  (an 8-neighbour path is at most ``1 / cos(22.5 deg) = 1.0824`` times the straight line).
- ``building_map``: random building-like occupancy grids (rooms, doors, clutter) for tests and
  benchmarks.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

CHAMFER_OVERESTIMATE = 1.0 / np.cos(np.pi / 8.0)   # 1.0824: worst 8-neighbour path / straight line


def fmm_distance(traversable: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """scikit-fmm geodesic distance, float64[H, W] in cells, ``inf`` unreachable or blocked.

    scikit-fmm puts the zero level set half a cell from a source cell, so 0.5 is added to get
    centre-to-centre distances (sources become 0).
    """
    import skfmm

    traversable = np.asarray(traversable, bool)
    sources = np.asarray(sources, bool) & traversable
    if not sources.any():
        return np.full(traversable.shape, np.inf)
    phi = np.where(sources, -1.0, 1.0)
    d = skfmm.distance(np.ma.MaskedArray(phi, ~traversable), dx=1.0)
    out = np.asarray(np.ma.filled(d, np.nan), np.float64) + 0.5
    out[sources] = 0.0
    out[~np.isfinite(out) | ~traversable] = np.inf
    return out


def chamfer_distance(traversable: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Shortest 8-neighbour path length, float64[H, W] in cells, ``inf`` unreachable or blocked.

    A diagonal step is allowed when at least one of the two cells it passes between is traversable
    (the kernel's no-corner-cutting rule), so reachability is 4-connected.
    """
    trav = np.asarray(traversable, bool)
    src = np.asarray(sources, bool) & trav
    H, W = trav.shape
    if not src.any():
        return np.full((H, W), np.inf)
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, weights = [], [], []
    for dr, dc, w in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, np.sqrt(2.0)), (1, -1, np.sqrt(2.0))):
        r0, r1 = slice(0, H - dr), slice(dr, H)
        c0, c1 = (slice(0, W - dc), slice(dc, W)) if dc >= 0 else (slice(-dc, W), slice(0, W + dc))
        ok = trav[r0, c0] & trav[r1, c1]
        if dr and dc:   # diagonal: one of the two axial cells between must be free
            ok &= trav[r1, c0] | trav[r0, c1]
        rows.append(idx[r0, c0][ok])
        cols.append(idx[r1, c1][ok])
        weights.append(np.full(int(ok.sum()), w))
    graph = sparse.coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                              shape=(H * W, H * W)).tocsr()
    dist = csgraph.dijkstra(graph, directed=False, indices=np.flatnonzero(src), min_only=True)
    out = dist.reshape(H, W)
    out[~trav] = np.inf
    return out


def building_map(rng: np.random.Generator, shape: tuple[int, int] = (480, 480),
                 clutter: int = 30) -> np.ndarray:
    """bool[H, W] obstacle grid: a border wall, a grid of rooms with one door per wall, clutter.

    Walls are 2 cells thick, doors 14-23 cells wide (at 5 cm cells: 0.7-1.2 m), clutter blocks
    4-19 cells.  ``clutter`` is scaled with the map area relative to 480x480.
    """
    H, W = shape
    occ = np.zeros((H, W), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    n = int(rng.integers(3, 6))
    cuts_r = _wall_positions(rng, H, n)
    cuts_c = _wall_positions(rng, W, n)
    for c in cuts_c:
        occ[:, c - 1:c + 1] = True
    for r in cuts_r:
        occ[r - 1:r + 1, :] = True
    edges_r, edges_c = np.r_[0, cuts_r, H], np.r_[0, cuts_c, W]
    for lo, hi in zip(edges_r[:-1], edges_r[1:]):       # a door in each vertical wall segment
        for c in cuts_c:
            start = rng.integers(lo + 4, max(lo + 5, hi - 26))
            occ[start:start + rng.integers(14, 24), c - 1:c + 1] = False
    for lo, hi in zip(edges_c[:-1], edges_c[1:]):       # and in each horizontal one
        for r in cuts_r:
            start = rng.integers(lo + 4, max(lo + 5, hi - 26))
            occ[r - 1:r + 1, start:start + rng.integers(14, 24)] = False
    n_clutter = max(1, round(clutter * H * W / 480 ** 2))
    for _ in range(n_clutter):
        r, c = rng.integers(5, max(6, H - 30)), rng.integers(5, max(6, W - 30))
        occ[r:r + rng.integers(4, 20), c:c + rng.integers(4, 20)] = True
    return occ


def _wall_positions(rng: np.random.Generator, size: int, n: int) -> np.ndarray:
    jitter = size // (4 * n)
    base = np.linspace(0, size, n + 1)[1:-1]
    return (base + rng.integers(-jitter, jitter + 1, n - 1)).astype(int)


def random_free_cell(rng: np.random.Generator, obstacle: np.ndarray) -> tuple[int, int]:
    """(row, col) of a uniformly drawn free cell of ``obstacle`` bool[H, W]."""
    free = np.argwhere(~obstacle)
    r, c = free[rng.integers(len(free))]
    return int(r), int(c)
