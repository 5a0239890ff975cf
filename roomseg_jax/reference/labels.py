"""Reference for ``roomseg_jax.kernels.labels``: scipy.ndimage.label, ids mapped to 1 + min flat index."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def label_components(mask: np.ndarray, connectivity: int = 8) -> np.ndarray:
    """int32[H, W]: scipy's components, each id replaced by 1 + its smallest flat index."""
    structure = np.ones((3, 3), bool) if connectivity == 8 else ndimage.generate_binary_structure(2, 1)
    lab, n = ndimage.label(mask, structure=structure)
    flat = lab.ravel()
    first = np.full(n + 1, -1, np.int64)
    order = np.flatnonzero(flat)                 # increasing flat index: the first hit of each id is its min
    ids, where = np.unique(flat[order], return_index=True)
    first[ids] = order[where]
    out = np.where(flat > 0, first[flat] + 1, 0)
    return out.reshape(mask.shape).astype(np.int32)
