"""Door candidates from ray-length jumps (paper Sec. III-A-1, geometric stage of door extraction).

From the robot, ``n_rays`` rays at equal angular steps (360: 1 degree) run over the scan's map up
to ``max_range`` cells (120 = 6 m), each stopping at the first cell that is not free. A disk of
``free_radius`` cells (30 = 1.5 m) around the robot counts as free, so the robot's own unknown or
noisy surroundings do not cut the rays short. Where two neighbouring rays ``i`` and ``i + 1``
(cyclically) differ in length by more than ``gap`` cells (15 = 0.75 m), the end point of the
*shorter* ray -- the near jamb of an opening -- is a candidate.

Output: one slot per neighbouring pair, ``points float32[n_rays, 2]`` (``(row, col)`` continuous
cell coordinates of the shorter ray's end, where it meets its first non-free cell) and ``valid
bool[n_rays]``. Static shapes, so the kernel vmaps over maps and poses; duplicates are left to the
host-side filters (``explore/doors/extraction.py``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.kernels.raycast import _raycast


def ray_angles(n_rays: int) -> np.ndarray:
    """float32[n_rays]: ``2 pi i / n_rays``, radians."""
    return (2 * np.pi * np.arange(n_rays) / n_rays).astype(np.float32)


def _check(free, origin, n_rays, max_range, gap, free_radius) -> None:
    if jnp.ndim(free) != 2 or jnp.result_type(free) != jnp.bool_:
        raise ValueError(f"door_candidates: free must be bool[H, W] (one map; vmap for a batch), "
                         f"got {jnp.result_type(free)}{list(jnp.shape(free))}")
    if jnp.shape(origin) != (2,):
        raise ValueError(f"door_candidates: origin must be float[2] (row, col), got shape {jnp.shape(origin)}")
    if int(n_rays) != n_rays or n_rays < 2:
        raise ValueError(f"door_candidates: n_rays must be an integer >= 2, got {n_rays}")
    if not (max_range > 0 and gap >= 0 and free_radius >= 0):
        raise ValueError(f"door_candidates: need max_range > 0, gap >= 0, free_radius >= 0; got {max_range}, {gap}, {free_radius}")
    if not isinstance(origin, jax.core.Tracer):
        o, (H, W) = np.asarray(origin, np.float64), jnp.shape(free)
        if not (np.all(np.isfinite(o)) and 0 <= o[0] < H and 0 <= o[1] < W):
            raise ValueError(f"door_candidates: origin {tuple(o)} is outside the {H}x{W} map")


def door_candidates(free, origin, *, n_rays: int = 360, max_range: float = 120, gap: float = 15,
                    free_radius: float = 30):
    """Ray-gap door candidates around ``origin`` (module docstring).

    Args:
      free: bool[H, W], the scan's free cells (everything else stops a ray).
      origin: float32[2], the robot's ``(row, col)`` in continuous cell coordinates.
      n_rays, max_range, gap, free_radius: static; counts and cells.

    Returns:
      ``(points float32[n_rays, 2], valid bool[n_rays])``; ``points[i]`` belongs to rays ``i, i+1``.
    """
    _check(free, origin, n_rays, max_range, gap, free_radius)
    H, W = jnp.shape(free)
    origin = jnp.asarray(origin, jnp.float32)
    rows = jnp.arange(H, dtype=jnp.float32)[:, None] + 0.5 - origin[0]
    cols = jnp.arange(W, dtype=jnp.float32)[None, :] + 0.5 - origin[1]
    near = rows * rows + cols * cols <= jnp.float32(free_radius) ** 2
    angles = jnp.asarray(ray_angles(int(n_rays)))
    length = _raycast(~(jnp.asarray(free) | near), origin, angles, float(max_range))
    nxt = jnp.roll(length, -1)
    shorter = jnp.where(length <= nxt, 0, 1)
    ang = jnp.where(shorter == 0, angles, jnp.roll(angles, -1))
    d = jnp.minimum(length, nxt)
    points = origin[None, :] + d[:, None] * jnp.stack([jnp.sin(ang), jnp.cos(ang)], axis=-1)
    return points, jnp.abs(length - nxt) > gap
