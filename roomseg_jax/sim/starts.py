"""Seeded start poses for episodes on a scene's passable cells."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def sample_starts(passable: np.ndarray, k: int, seed: int, clearance_cells: float = 7.0) -> np.ndarray:
    """float32[k, 3] (row, col, heading): seeded starts in the largest free component of
    ``passable`` bool[H, W], more than ``clearance_cells`` from its edge where such cells exist."""
    lab, n = ndimage.label(passable, structure=np.ones((3, 3), bool))
    if n == 0:
        raise ValueError("the map has no free cell to start from")
    big = lab == (np.argmax(np.bincount(lab.ravel())[1:]) + 1)
    ok = big & (ndimage.distance_transform_edt(big) > clearance_cells)
    cells = np.argwhere(ok if ok.any() else big)
    rng = np.random.default_rng(seed)
    pick = cells[rng.choice(len(cells), size=k, replace=len(cells) < k)]
    heading = rng.uniform(-np.pi, np.pi, size=k)
    return np.concatenate([pick + 0.5, heading[:, None]], 1).astype(np.float32)
