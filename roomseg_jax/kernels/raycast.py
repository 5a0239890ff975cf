"""2-D rays on a grid: distance to the first obstacle, by exact cell traversal (Amanatides-Woo).

CONTRACT ``raycast(obstacle bool[H,W], origin float32[2], angles float32[R], max_range) -> float32[R]``.

A ray from ``origin = (row, col)`` (continuous cell coordinates: cell ``(r, c)`` spans
``[r, r+1) x [c, c+1)``) with angle ``a`` moves along ``(sin a, cos a)`` in ``(row, col)``. It
enters a new cell every time it crosses a grid line. Instead of walking those crossings one at a
time (a sequential loop), all of them are computed at once: the ``k``-th horizontal grid line
crossed is met at ``t = t0_r + k / |sin a|``, the ``k``-th vertical one at ``t = t0_c + k / |cos a|``,
and the cell entered at each crossing is read off the ray's position there. The answer is the
smallest crossing time whose entered cell is an obstacle or off the map (the map border counts as
a hit at the border distance), ``0`` if the origin's own cell is an obstacle or off the map, and
``max_range`` where nothing is met within it.

Corners: where a crossing passes within ``_CORNER_EPS`` cells of a grid corner, *both* cells beside
the corner are tested, so a ray can never slip between two diagonally touching obstacle cells (a
one-cell wall drawn on a diagonal); an exact traversal through a corner visits one of them.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

_CORNER_EPS = 1e-4   # cells: crossings this close to a grid corner test both cells beside it


def _crossings(start, direction, max_range: float, n: int):
    """Times (float32[R, n]) of the first ``n`` grid-line crossings along one axis, inf if none."""
    step = jnp.where(direction > 0, 1.0, -1.0)
    first_line = jnp.where(direction > 0, jnp.floor(start) + 1.0, jnp.floor(start))
    moving = jnp.abs(direction) > 1e-12
    inv = 1.0 / jnp.where(moving, jnp.abs(direction), 1.0)
    t0 = (first_line - start) * step * inv
    t = t0[:, None] + jnp.arange(n, dtype=jnp.float32)[None, :] * inv[:, None]
    return jnp.where(moving[:, None] & (t <= max_range), t, jnp.inf), first_line, step


def _blocked(obstacle, rows, cols):
    """bool: the cell (rows, cols) (int32, any shape) is an obstacle or off the map."""
    H, W = obstacle.shape
    inside = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
    flat = jnp.clip(rows, 0, H - 1) * W + jnp.clip(cols, 0, W - 1)
    return ~inside | obstacle.reshape(-1)[flat]


def _first_hit_on_lines(obstacle, t, line0, step, cross_start, cross_dir, lines_are_rows: bool, max_range: float):
    """Earliest crossing time (float32[R]) of one family of grid lines that enters a blocked cell."""
    k = jnp.arange(t.shape[1], dtype=jnp.float32)[None, :]
    line = line0[:, None] + k * step[:, None]                        # the grid line crossed
    entered = (line - jnp.where(step > 0, 0.0, 1.0)[:, None]).astype(jnp.int32)
    other = cross_start[:, None] + jnp.minimum(t, max_range + 1.0) * cross_dir[:, None]
    lo = jnp.floor(other - _CORNER_EPS).astype(jnp.int32)
    hi = jnp.floor(other + _CORNER_EPS).astype(jnp.int32)
    if lines_are_rows:
        hit = _blocked(obstacle, entered, lo) | _blocked(obstacle, entered, hi)
    else:
        hit = _blocked(obstacle, lo, entered) | _blocked(obstacle, hi, entered)
    return jnp.min(jnp.where(hit & jnp.isfinite(t), t, jnp.inf), axis=1)


def _raycast(obstacle, origin, angles, max_range: float):
    n = int(math.ceil(max_range)) + 2
    y, x = origin[0], origin[1]
    dy, dx = jnp.sin(angles), jnp.cos(angles)
    ys, xs = jnp.full_like(dy, y), jnp.full_like(dx, x)
    t_r, row0, step_r = _crossings(ys, dy, max_range, n)
    t_c, col0, step_c = _crossings(xs, dx, max_range, n)
    hit_r = _first_hit_on_lines(obstacle, t_r, row0, step_r, xs, dx, True, max_range)
    hit_c = _first_hit_on_lines(obstacle, t_c, col0, step_c, ys, dy, False, max_range)
    own = _blocked(obstacle, jnp.floor(y).astype(jnp.int32), jnp.floor(x).astype(jnp.int32))
    dist = jnp.minimum(jnp.minimum(hit_r, hit_c), jnp.float32(max_range))
    return jnp.where(own | ~jnp.isfinite(angles), 0.0, dist).astype(jnp.float32)


_raycast_jit = jax.jit(_raycast, static_argnums=3)


def check_raycast_inputs(obstacle, origin, angles, max_range) -> float:
    """Raises a clear error on bad input; returns ``max_range`` as a Python float."""
    if jnp.ndim(obstacle) != 2:
        raise ValueError(f"raycast: obstacle must be bool[H, W] (one map; vmap for a batch), got shape {jnp.shape(obstacle)}")
    if jnp.result_type(obstacle) != jnp.bool_:
        raise TypeError(f"raycast: obstacle must be bool, got dtype {jnp.result_type(obstacle)}")
    if jnp.shape(origin) != (2,):
        raise ValueError(f"raycast: origin must be float[2] (row, col), got shape {jnp.shape(origin)}")
    if jnp.ndim(angles) != 1:
        raise ValueError(f"raycast: angles must be float[R] radians, got shape {jnp.shape(angles)}")
    if isinstance(max_range, jax.core.Tracer):
        raise TypeError("raycast: max_range must be a static Python number (it sets the number of crossings)")
    max_range = float(max_range)
    if not (max_range > 0 and math.isfinite(max_range)):
        raise ValueError(f"raycast: max_range must be positive and finite, got {max_range}")
    if not isinstance(origin, jax.core.Tracer):
        o = np.asarray(origin, np.float64)
        H, W = jnp.shape(obstacle)
        if not (np.all(np.isfinite(o)) and 0 <= o[0] < H and 0 <= o[1] < W):
            raise ValueError(f"raycast: origin {tuple(o)} is outside the {H}x{W} map")
    if not isinstance(angles, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(angles))):
        raise ValueError("raycast: angles must be finite radians (got NaN or inf)")
    return max_range


def raycast(obstacle, origin, angles, max_range):
    """Distance in cells from ``origin`` to the first obstacle along each ray (module docstring).

    Args:
      obstacle: bool[H, W], True = blocks the ray.
      origin: float32[2], ``(row, col)`` in continuous cell coordinates (a cell centre is ``r + 0.5``).
      angles: float32[R], radians; direction ``(sin a, cos a)`` in ``(row, col)``.
      max_range: static Python number, cells.

    Returns:
      float32[R], in ``[0, max_range]``: ``max_range`` where no obstacle (nor the border) is met.
      An origin outside the map or a non-finite angle raises ``ValueError`` when concrete; traced
      (under jit / vmap), such rays return ``0`` (the origin's cell counts as blocked).
    """
    max_range = check_raycast_inputs(obstacle, origin, angles, max_range)
    return _raycast_jit(jnp.asarray(obstacle), jnp.asarray(origin, jnp.float32),
                        jnp.asarray(angles, jnp.float32), max_range)
