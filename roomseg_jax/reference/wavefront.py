"""References for ``roomseg_jax.kernels.wavefront``: a Python deque BFS and a scipy.ndimage.label version."""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy import ndimage

_EIGHT = np.ones((3, 3), bool)


def _frontier(region: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """Unknown cells with an 8-neighbour in region (the cell itself not counted)."""
    H, W = region.shape
    p = np.pad(region, 1)
    near = np.zeros_like(region)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                near |= p[1 + dr:1 + dr + H, 1 + dc:1 + dc + W]
    return unknown & near


def wavefront_bfs(free, blocked, unknown, seed, include_seed: bool = True):
    """(region, frontier) by a deque BFS over 8-neighbours (the original's algorithm, without its list cost)."""
    H, W = free.shape
    trav = free & ~blocked
    region = np.zeros((H, W), bool)
    r0, c0 = int(seed[0]), int(seed[1])
    if not (include_seed or trav[r0, c0]):
        return region, region.copy()
    region[r0, c0] = True
    q = deque([(r0, c0)])
    while q:
        r, c = q.popleft()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < H and 0 <= cc < W and trav[rr, cc] and not region[rr, cc]:
                    region[rr, cc] = True
                    q.append((rr, cc))
    return region, _frontier(region, unknown)


def wavefront_label(free, blocked, unknown, seed, include_seed: bool = True):
    """(region, frontier) from scipy.ndimage.label's 8-connected components."""
    trav = free & ~blocked
    r0, c0 = int(seed[0]), int(seed[1])
    if include_seed:
        trav = trav.copy()
        trav[r0, c0] = True
    lab, _ = ndimage.label(trav, structure=_EIGHT)
    region = (lab == lab[r0, c0]) & (lab[r0, c0] > 0)
    return region, _frontier(region, unknown)
