"""2.5-D egocentric RGB-D renderer with per-pixel surface ids (stands in for Habitat's sensors).

Geometry (per column, exact): image column ``j`` looks along the map direction
``a_j = heading + atan(x_j)`` (camera.py). Its 2-D ray is traversed cell by cell (Amanatides-Woo
grid traversal, K steps in one ``lax.scan``); cell ``k`` spans planar depths ``[z_in, z_out]``.
A pixel row with upward tangent ``y`` is at height ``h + y z`` at planar depth ``z``. Every occupied
cell stands on the floor or hangs from the ceiling (scene rule), so for one column:

* a standing cell ``[0, t]`` blocks row ``y`` iff ``y <= hi_k = max_z (t - h) / z`` over its span
  (or the floor comes first); the first such ``k`` is a binary search in the running max of ``hi``;
* a hanging cell ``[b, ceiling]`` blocks row ``y`` iff ``y >= lo_k = min_z (b - h) / z`` (or the
  ceiling comes first); the first such ``k`` is a binary search in the running min of ``lo``.

The pixel's depth is the nearest of those two hits, the floor ``h / -y`` and the ceiling
``(ceiling - h) / y``. A hit inside a cell's span (``z > z_in``) is its top or bottom face.
Colour: surface base colour x face shading x distance falloff x a light world-space texture, plus
pixel noise; texture and noise amplitudes and the falloff come per scene (``style``).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp

from roomseg_jax.kernels.camera import CameraIntrinsics

NO_SURFACE = 0       # surface row of "nothing"
CEILING_SURFACE = 1  # surface row of the ceiling
_FAR = 1.0e9         # finite stand-in for "no hit" (inf - inf would be NaN)


class RenderArrays(NamedTuple):
    """The scene arrays the renderer reads (one scene; vmap adds a leading axis)."""

    top_m: chex.Array          # float32[H, W] top of each cell's occupied interval, metres (0: empty)
    bottom_m: chex.Array       # float32[H, W] bottom of the interval, metres
    surface: chex.Array        # int32[H, W] surface row of the cell's object
    floor_surface: chex.Array  # int32[H, W] surface row of the floor under the cell
    surface_rgb: chex.Array    # float32[S, 3] base colour in [0, 1]
    band_m: chex.Array         # float32[S, 2] height band (lo, hi); a hit outside shows band_surface
    band_surface: chex.Array   # int32[S]
    ceiling_m: chex.Array      # float32[]
    style: chex.Array          # float32[3] texture amplitude, noise amplitude, falloff per metre


def n_steps(camera: CameraIntrinsics, cell_m: float) -> int:
    """Grid-traversal steps that cover ``max_depth_m`` of planar depth in every column."""
    x_max = float(abs(camera.column_tangents()).max())
    horizontal_cells = camera.max_depth_m / cell_m * math.sqrt(1.0 + x_max * x_max)
    return int(math.ceil(horizontal_cells * math.sqrt(2.0))) + 2


def _hash01(a: chex.Array, b: chex.Array, c: chex.Array) -> chex.Array:
    """Deterministic per-integer-triple pseudo-random value in [0, 1) (integer hash)."""
    x = (a.astype(jnp.uint32) * jnp.uint32(0x8DA6B343)) ^ (b.astype(jnp.uint32) * jnp.uint32(0xD8163841)) \
        ^ (c.astype(jnp.uint32) * jnp.uint32(0xCB1AB31F))
    x = x ^ (x >> 13)
    x = x * jnp.uint32(0x5BD1E995)
    x = x ^ (x >> 15)
    return (x >> 8).astype(jnp.float32) / float(1 << 24)


def _traverse(arrays: RenderArrays, origin: chex.Array, d_row: chex.Array, d_col: chex.Array, k: int):
    """Walks K cells along each column's ray. Returns per step ``[K, W]``: t_in, t_out (cells),
    top, bottom, surface, entry side (0: crossed a row boundary, 1: a column boundary)."""
    H, W = arrays.top_m.shape
    r0, c0 = origin[0], origin[1]
    step_r = jnp.where(d_row >= 0, 1, -1).astype(jnp.int32)
    step_c = jnp.where(d_col >= 0, 1, -1).astype(jnp.int32)
    inv_r = 1.0 / jnp.maximum(jnp.abs(d_row), 1e-9)
    inv_c = 1.0 / jnp.maximum(jnp.abs(d_col), 1e-9)
    ir = jnp.floor(r0).astype(jnp.int32) * jnp.ones_like(step_r)
    ic = jnp.floor(c0).astype(jnp.int32) * jnp.ones_like(step_c)
    next_r = jnp.where(d_row >= 0, jnp.floor(r0) + 1.0 - r0, r0 - jnp.floor(r0)) * inv_r
    next_c = jnp.where(d_col >= 0, jnp.floor(c0) + 1.0 - c0, c0 - jnp.floor(c0)) * inv_c
    top_flat, bottom_flat, surf_flat = (a.reshape(-1) for a in (arrays.top_m, arrays.bottom_m, arrays.surface))
    ceiling = arrays.ceiling_m

    def body(carry, _):
        ir, ic, next_r, next_c, t_in, side = carry
        inside = (ir >= 0) & (ir < H) & (ic >= 0) & (ic < W)
        flat = jnp.clip(ir, 0, H - 1) * W + jnp.clip(ic, 0, W - 1)
        top = jnp.where(inside, top_flat[flat], ceiling)        # off the grid: a wall
        bottom = jnp.where(inside, bottom_flat[flat], 0.0)
        surf = jnp.where(inside, surf_flat[flat], NO_SURFACE)
        row_first = next_r < next_c
        t_out = jnp.minimum(next_r, next_c)
        out = (t_in, t_out, top, bottom, surf, side)
        carry = (jnp.where(row_first, ir + step_r, ir), jnp.where(row_first, ic, ic + step_c),
                 jnp.where(row_first, next_r + inv_r, next_r), jnp.where(row_first, next_c, next_c + inv_c),
                 t_out, jnp.where(row_first, 0, 1).astype(jnp.int32))
        return carry, out

    init = (ir, ic, next_r, next_c, jnp.zeros_like(next_r), jnp.zeros_like(step_r))
    _, steps = jax.lax.scan(body, init, None, length=k)
    return steps


def _first_hits(hi: chex.Array, lo: chex.Array, y: chex.Array):
    """Per column, first step whose running max of ``hi`` >= y and whose running min of ``lo`` <= y.

    hi, lo: float32[K, W]; y: float32[h] row tangents. Returns int32[h, W] twice (K: none).
    """
    run_hi = jax.lax.associative_scan(jnp.maximum, hi, axis=0)
    run_lo = jax.lax.associative_scan(jnp.minimum, lo, axis=0)
    search = jax.vmap(lambda a, v: jnp.searchsorted(a, v, side="left", method="scan"), in_axes=(1, None), out_axes=1)
    return search(run_hi, y), search(-run_lo, -y)


@functools.partial(jax.jit, static_argnames=("camera", "cell_m"))
def render_rgbd(arrays: RenderArrays, pose: chex.Array, camera: CameraIntrinsics = CameraIntrinsics(),
                cell_m: float = 0.05):
    """Renders one egocentric RGB-D frame with surface ids.

    arrays: one scene's ``RenderArrays`` (grid ``[H, W]`` of ``cell_m`` cells).
    pose: float32[3] (row, col, heading) in cells and radians (camera at ``camera.height_m``).
    Returns ``rgb uint8[h, w, 3]``, ``depth float32[h, w]`` (planar z-depth, metres, clipped at
    ``camera.max_depth_m``) and ``surface int32[h, w]`` (surface row hit; the floor's material row
    for floor pixels, ``CEILING_SURFACE`` for the ceiling). Batch with ``jax.vmap`` over poses
    (agents, the 12 views of a scan) and over scenes.
    """
    chex.assert_shape(pose, (3,))
    h_cam = camera.height_m
    x = jnp.asarray(camera.column_tangents())                 # [w]
    y = jnp.asarray(camera.row_tangents())                    # [h]
    angle = pose[2] + jnp.arctan(x)
    d_row, d_col = jnp.sin(angle), jnp.cos(angle)
    z_per_cell = cell_m / jnp.sqrt(1.0 + x * x)               # planar metres per horizontal cell
    t_in, t_out, top, bottom, surf, side = _traverse(arrays, pose[:2], d_row, d_col, n_steps(camera, cell_m))
    z_in = jnp.maximum(t_in * z_per_cell, 1e-6)
    z_out = t_out * z_per_cell
    ceiling = arrays.ceiling_m
    occupied = top > 0.0
    standing = occupied & (bottom <= 0.0)
    hanging = occupied & (top >= ceiling - 1e-4)
    hi = jnp.where(standing, (top - h_cam) / jnp.where(top >= h_cam, z_in, z_out), -_FAR)
    lo = jnp.where(hanging, (bottom - h_cam) / jnp.where(bottom <= h_cam, z_in, z_out), _FAR)
    k_std, k_hang = _first_hits(hi, lo, y)                    # [h, w]

    n_k = t_in.shape[0]
    cols = jnp.arange(x.shape[0])[None, :]
    yy = y[:, None]

    def at(a, k):
        return a[jnp.clip(k, 0, n_k - 1), cols]

    z_std = jnp.where(yy < 0, jnp.maximum(at(z_in, k_std), (at(top, k_std) - h_cam) / jnp.minimum(yy, -1e-9)), at(z_in, k_std))
    z_std = jnp.where(k_std < n_k, z_std, _FAR)
    z_hang = jnp.where(yy > 0, jnp.maximum(at(z_in, k_hang), (at(bottom, k_hang) - h_cam) / jnp.maximum(yy, 1e-9)), at(z_in, k_hang))
    z_hang = jnp.where(k_hang < n_k, z_hang, _FAR)
    z_floor = jnp.where(yy < 0, h_cam / jnp.maximum(-yy, 1e-9), _FAR) * jnp.ones_like(z_std)
    z_ceil = jnp.where(yy > 0, (ceiling - h_cam) / jnp.maximum(yy, 1e-9), _FAR) * jnp.ones_like(z_std)
    cand = jnp.stack([z_std, z_hang, z_floor, z_ceil])        # [4, h, w]
    which = jnp.argmin(cand, axis=0)
    z = jnp.min(cand, axis=0)

    # hit point in the map (cells) and height (metres)
    t_hit = z / z_per_cell[None, :]
    pr = pose[0] + t_hit * d_row[None, :]
    pc = pose[1] + t_hit * d_col[None, :]
    hgt = h_cam + yy * z
    H, W = arrays.top_m.shape
    cell_r = jnp.clip(jnp.floor(pr), 0, H - 1).astype(jnp.int32)
    cell_c = jnp.clip(jnp.floor(pc), 0, W - 1).astype(jnp.int32)
    k_obj = jnp.where(which == 0, k_std, k_hang)
    s_obj = at(surf, k_obj)
    band = arrays.band_m[s_obj]
    s_obj = jnp.where((hgt < band[..., 0]) | (hgt > band[..., 1]), arrays.band_surface[s_obj], s_obj)
    s_floor = arrays.floor_surface[cell_r, cell_c]
    sid = jnp.select([which <= 1, which == 2], [s_obj, s_floor], CEILING_SURFACE)
    sid = jnp.where(z >= _FAR, NO_SURFACE, sid).astype(jnp.int32)

    # shading: face orientation, distance falloff, world texture, pixel noise
    face_in = z <= at(z_in, k_obj) + 1e-6
    vertical = jnp.where(at(side, k_obj) == 0, 1.0, 0.8)
    object_shade = jnp.where(face_in, vertical, jnp.where(which == 0, 1.1, 0.7))
    shade = jnp.select([which <= 1, which == 2], [object_shade, 0.9], 0.97)
    falloff = 1.0 / (1.0 + arrays.style[2] * jnp.minimum(z, camera.max_depth_m))
    tex = _hash01(jnp.floor(pr * 0.5).astype(jnp.int32), jnp.floor(pc * 0.5).astype(jnp.int32),
                  jnp.floor(hgt * 8.0).astype(jnp.int32)) - 0.5
    seed = jnp.floor(pose[0] * 131.0 + pose[1] * 17.0 + pose[2] * 1e4).astype(jnp.int32)
    rows = jnp.arange(y.shape[0])[:, None]
    noise = _hash01(rows * jnp.ones_like(cols), cols * jnp.ones_like(rows), seed * jnp.ones_like(z, jnp.int32)) - 0.5
    base = arrays.surface_rgb[sid]                            # [h, w, 3]
    lum = shade * falloff * (1.0 + arrays.style[0] * tex)
    rgb = base * lum[..., None] + arrays.style[1] * noise[..., None]
    rgb = jnp.round(jnp.clip(rgb, 0.0, 1.0) * 255.0).astype(jnp.uint8)
    depth = jnp.minimum(z, camera.max_depth_m).astype(jnp.float32)
    return rgb, depth, sid
