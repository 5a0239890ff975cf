"""NumPy / SciPy references for ``roomseg_jax.kernels.planner`` (same conventions, plain loops)."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

FORWARD, TURN_LEFT, TURN_RIGHT, STOP = 0, 1, 2, 3


def inflate(obstacle: np.ndarray, radius_cells: float) -> np.ndarray:
    """bool[H, W]: binary dilation by the disc ``dr^2 + dc^2 <= radius_cells^2``."""
    k = int(math.floor(radius_cells))
    if k < 1:
        return np.asarray(obstacle, bool).copy()
    dr, dc = np.mgrid[-k:k + 1, -k:k + 1]
    disc = dr ** 2 + dc ** 2 <= radius_cells ** 2 + 1e-9
    return ndimage.binary_dilation(obstacle, structure=disc)


def short_term_goal(dist: np.ndarray, pose: np.ndarray, radius_cells: int, slack: float = 1.5) -> np.ndarray:
    """float[2]: centre of the smallest locally consistent finite cell within the radius (loop)."""
    H, W = dist.shape
    pos = np.asarray(pose[:2], np.float64)
    r0, c0 = int(math.floor(pos[0])), int(math.floor(pos[1]))
    own = dist[min(max(r0, 0), H - 1), min(max(c0, 0), W - 1)]
    best, best_val = None, np.inf
    for r in range(H):
        for c in range(W):
            centre = np.array([r + 0.5, c + 0.5])
            gap = float(np.linalg.norm(centre - pos))
            v = dist[r, c]
            if gap > radius_cells or not np.isfinite(v):
                continue
            if np.isfinite(own) and v < own - gap - slack:
                continue
            if v < best_val:
                best, best_val = centre, v
    return pos.copy() if best is None else best


def steer_action(pose: np.ndarray, target_rc: np.ndarray, turn_threshold_rad: float,
                 stop_radius_cells: float = 0.5) -> int:
    """Action id: STOP near the target, FORWARD when aligned, else turn toward it."""
    dr, dc = float(target_rc[0] - pose[0]), float(target_rc[1] - pose[1])
    if not all(map(math.isfinite, (dr, dc, float(pose[2])))) or math.hypot(dr, dc) < stop_radius_cells:
        return STOP
    error = math.remainder(math.atan2(dr, dc) - float(pose[2]), 2 * math.pi)
    if abs(error) < turn_threshold_rad:
        return FORWARD
    return TURN_RIGHT if error > 0 else TURN_LEFT
