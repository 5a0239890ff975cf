"""Benchmark maps: rooms on a grid with door gaps, furniture blocks and a border wall (seeded)."""

from __future__ import annotations

import numpy as np


def building_map(rng: np.random.Generator, H: int = 480, W: int = 480) -> np.ndarray:
    """bool[H, W] occupancy: walls 2 cells thick with doors 14-24 cells wide, 20-40 clutter blocks."""
    occ = np.zeros((H, W), bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    n = int(rng.integers(3, 6))
    xs = (np.linspace(0, W, n + 1)[1:-1] + rng.integers(-W // (4 * n), W // (4 * n) + 1, n - 1)).astype(int)
    ys = (np.linspace(0, H, n + 1)[1:-1] + rng.integers(-H // (4 * n), H // (4 * n) + 1, n - 1)).astype(int)
    for x in xs:
        occ[:, x - 1:x + 1] = True
    for y in ys:
        occ[y - 1:y + 1, :] = True
    ex, ey = np.r_[0, xs, W], np.r_[0, ys, H]
    for i in range(len(ey) - 1):
        for x in xs:
            c = rng.integers(ey[i] + 4, max(ey[i] + 5, ey[i + 1] - 26))
            occ[c:c + rng.integers(14, 24), x - 1:x + 1] = False
    for j in range(len(ex) - 1):
        for y in ys:
            c = rng.integers(ex[j] + 4, max(ex[j] + 5, ex[j + 1] - 26))
            occ[y - 1:y + 1, c:c + rng.integers(14, 24)] = False
    for _ in range(int(rng.integers(20, 40))):
        y, x = rng.integers(5, H - 30), rng.integers(5, W - 30)
        occ[y:y + rng.integers(4, 20), x:x + rng.integers(4, 20)] = True
    return occ


def free_cell(rng: np.random.Generator, occ: np.ndarray) -> np.ndarray:
    """int64[2]: a random free cell."""
    free = np.argwhere(~occ)
    return free[rng.integers(len(free))]
