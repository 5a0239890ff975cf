"""References for ``roomseg_jax.kernels.raycast``.

* ``raycast_dda``: an exact Amanatides-Woo walk, one cell at a time (correctness reference).
* ``raycast_cv2_walk``: the original's way (speed reference): draw each ray with ``cv2.line`` on a
  blank image of the map's size, collect its pixels, walk them outward from the robot until the
  first obstacle. It works on whole pixels (the ray starts at the origin's cell), so it agrees with
  the exact traversal only to about a cell and may slip through a diagonal wall.
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def _dda_one(obstacle: np.ndarray, y: float, x: float, angle: float, max_range: float) -> float:
    H, W = obstacle.shape
    dy, dx = math.sin(angle), math.cos(angle)
    r, c = math.floor(y), math.floor(x)
    step_r, step_c = (1 if dy > 0 else -1), (1 if dx > 0 else -1)
    t_r = ((r + (step_r > 0)) - y) / dy if dy != 0 else math.inf
    t_c = ((c + (step_c > 0)) - x) / dx if dx != 0 else math.inf
    d_r = abs(1 / dy) if dy != 0 else math.inf
    d_c = abs(1 / dx) if dx != 0 else math.inf
    t = 0.0
    while t <= max_range:
        if not (0 <= r < H and 0 <= c < W) or obstacle[r, c]:
            return min(t, max_range)
        if t_r < t_c:
            t, t_r, r = t_r, t_r + d_r, r + step_r
        else:
            t, t_c, c = t_c, t_c + d_c, c + step_c
    return max_range


def raycast_dda(obstacle: np.ndarray, origin, angles, max_range: float) -> np.ndarray:
    """float32[R]: exact traversal distance in cells (same contract as the kernel)."""
    y, x = float(origin[0]), float(origin[1])
    return np.array([_dda_one(obstacle, y, x, float(a), float(max_range)) for a in np.asarray(angles)], np.float32)


def raycast_cv2_walk(obstacle: np.ndarray, origin, angles, max_range: float) -> np.ndarray:
    """float32[R]: the original's per-ray ``cv2.line`` + walk, distances from the origin's cell centre."""
    H, W = obstacle.shape
    r0, c0 = int(origin[0]), int(origin[1])
    out = np.empty(len(angles), np.float32)
    for i, a in enumerate(np.asarray(angles, np.float64)):
        canvas = np.zeros((H, W), np.uint8)
        end = (int(round(c0 + max_range * math.cos(a))), int(round(r0 + max_range * math.sin(a))))
        cv2.line(canvas, (c0, r0), end, 1)
        pts = np.argwhere(canvas > 0)
        d = np.hypot(pts[:, 0] - r0, pts[:, 1] - c0)
        out[i] = max_range
        for k in np.argsort(d, kind="stable"):
            if obstacle[pts[k, 0], pts[k, 1]]:
                out[i] = min(d[k], max_range)
                break
    return out
