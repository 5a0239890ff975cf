"""Naive NumPy reference for ``roomseg_jax.kernels.render``: a per-pixel 3-D ray march.

Every pixel's ray is marched in small planar-depth steps ``dz`` from the camera; the first sample
that lies below the floor, above the ceiling, off the grid, or inside a cell's occupied interval
``[bottom_m, top_m]`` is the hit. Nothing here shares code with the kernel (no column trick, no
traversal); only the camera convention of camera.py is common. Depth error <= dz.
"""

from __future__ import annotations

import numpy as np

from roomseg_jax.kernels.camera import CameraIntrinsics

NO_SURFACE = 0
CEILING_SURFACE = 1


def render_depth_surface(top_m, bottom_m, surface, floor_surface, band_m, band_surface, ceiling_m,
                         pose, camera: CameraIntrinsics = CameraIntrinsics(), cell_m: float = 0.05,
                         dz: float = 0.004):
    """Returns ``depth float32[h, w]`` (planar metres, clipped at max depth) and ``surface int32[h, w]``.

    Arrays as in ``RenderArrays`` (NumPy); pose = (row, col, heading) in cells and radians."""
    top_m, bottom_m = np.asarray(top_m, np.float64), np.asarray(bottom_m, np.float64)
    H, W = top_m.shape
    r0, c0, a = (float(v) for v in pose)
    x = camera.column_tangents().astype(np.float64)[None, :]
    y = camera.row_tangents().astype(np.float64)[:, None]
    fwd = np.array([np.sin(a), np.cos(a)])
    right = np.array([np.cos(a), -np.sin(a)])
    d_row = np.broadcast_to((fwd[0] + x * right[0]) / cell_m, (y.shape[0], x.shape[1]))   # cells per metre of z
    d_col = np.broadcast_to((fwd[1] + x * right[1]) / cell_m, d_row.shape)
    d_up = np.broadcast_to(y, d_row.shape)
    depth = np.full(d_row.shape, camera.max_depth_m)
    sid = np.full(d_row.shape, NO_SURFACE, np.int64)
    todo = np.ones(d_row.shape, bool)
    h_cam = camera.height_m
    for z in np.arange(dz, camera.max_depth_m + dz, dz):
        if not todo.any():
            break
        pr, pc, ph = r0 + z * d_row, c0 + z * d_col, h_cam + z * d_up
        ir, ic = np.floor(pr).astype(np.int64), np.floor(pc).astype(np.int64)
        off = (ir < 0) | (ir >= H) | (ic < 0) | (ic >= W)
        irc, icc = np.clip(ir, 0, H - 1), np.clip(ic, 0, W - 1)
        t, b = top_m[irc, icc], bottom_m[irc, icc]
        in_obj = (t > 0) & (ph >= b) & (ph <= t)
        floor_hit = ph <= 0
        ceil_hit = ph >= ceiling_m
        hit = todo & (off | in_obj | floor_hit | ceil_hit)
        if hit.any():
            s_obj = surface[irc, icc]
            band = band_m[s_obj]
            s_obj = np.where((ph < band[..., 0]) | (ph > band[..., 1]), band_surface[s_obj], s_obj)
            s = np.where(floor_hit, floor_surface[irc, icc], np.where(ceil_hit, CEILING_SURFACE, s_obj))
            s = np.where(off & ~floor_hit & ~ceil_hit, NO_SURFACE, s)
            depth[hit] = z
            sid[hit] = s[hit]
            todo &= ~hit
    return np.minimum(depth, camera.max_depth_m).astype(np.float32), sid.astype(np.int32)
