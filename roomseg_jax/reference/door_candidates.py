"""Reference for ``roomseg_jax.kernels.door_candidates``: the same rule on an exact DDA walk, in NumPy."""

from __future__ import annotations

import numpy as np

from roomseg_jax.reference.raycast import raycast_dda


def door_candidates(free: np.ndarray, origin, *, n_rays: int = 360, max_range: float = 120, gap: float = 15,
                    free_radius: float = 30):
    """(points float32[n_rays, 2], valid bool[n_rays]), pair ``i`` = rays ``i`` and ``(i + 1) % n_rays``."""
    H, W = free.shape
    rr, cc = np.meshgrid(np.arange(H) + 0.5 - origin[0], np.arange(W) + 0.5 - origin[1], indexing="ij")
    near = rr ** 2 + cc ** 2 <= free_radius ** 2
    angles = (2 * np.pi * np.arange(n_rays) / n_rays).astype(np.float32)
    length = raycast_dda(~(free | near), origin, angles, max_range)
    points = np.zeros((n_rays, 2), np.float32)
    valid = np.zeros(n_rays, bool)
    for i in range(n_rays):
        j = (i + 1) % n_rays
        k = i if length[i] <= length[j] else j
        points[i] = origin[0] + length[k] * np.sin(angles[k]), origin[1] + length[k] * np.cos(angles[k])
        valid[i] = abs(length[i] - length[j]) > gap
    return points, valid
