"""NumPy reference of ``roomseg_jax.kernels.projection`` (parity tests and benchmarks).

Same geometry as the kernel (see its module docstring), written the plain way: points binned with
``np.add.at``; the carving test evaluated on *every* map cell (no window), each column's limit
found with a Python loop over the image columns.
"""

from __future__ import annotations

import numpy as np

from roomseg_jax.kernels.camera import CameraIntrinsics

BAND_EDGES_M = (0.25, 1.5)


def world_points(depth_m: np.ndarray, pose: np.ndarray, camera: CameraIntrinsics, cell_m: float):
    """(row, col, height_m) float32 arrays of the image's shape."""
    z = depth_m.astype(np.float32)
    x = camera.column_tangents()[None, :]
    y = camera.row_tangents()[:, None]
    a = np.float32(pose[2])
    s, c = np.sin(a), np.cos(a)
    row = pose[0] + (z * s + z * x * c) / np.float32(cell_m)
    col = pose[1] + (z * c - z * x * s) / np.float32(cell_m)
    return row.astype(np.float32), col.astype(np.float32), (camera.height_m + z * y).astype(np.float32)


def band(height_m: np.ndarray) -> np.ndarray:
    return (height_m >= BAND_EDGES_M[0]).astype(np.int64) + (height_m >= BAND_EDGES_M[1])


def valid_depth(depth_m: np.ndarray, mask) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(depth_m) & (depth_m > 0)
    return ok if mask is None else ok & mask


def bin_points(row, col, keep, H: int, W: int):
    """(r, c, kept) integer cells of the kept points that land on the map."""
    with np.errstate(invalid="ignore"):
        r = np.floor(row).astype(np.int64)
        c = np.floor(col).astype(np.int64)
    ok = keep & (r >= 0) & (r < H) & (c >= 0) & (c < W)
    return r[ok], c[ok], ok


def column_limits(depth_m, valid, height_m, sensor_range_m: float) -> np.ndarray:
    """float32[w]: carving limit of each image column (planar depth, metres; min over j-1, j, j+1)."""
    h, w = depth_m.shape
    out = np.zeros(w, np.float32)
    for j in range(w):
        v = valid[:, j]
        if not v.any():
            continue
        obst = v & (depth_m[:, j] <= sensor_range_m) & (band(height_m[:, j]) == 1)
        out[j] = min(float(depth_m[obst, j].min()), sensor_range_m) if obst.any() else sensor_range_m
    return np.array([out[max(j - 1, 0):j + 2].min() for j in range(w)], np.float32)


def carve(H: int, W: int, pose, limits, camera: CameraIntrinsics, cell_m: float) -> np.ndarray:
    """bool[H, W]: cells whose centre lies in a column's sector, ahead, not beyond its limit."""
    rr, cc = np.meshgrid(np.arange(H, dtype=np.float32) + 0.5, np.arange(W, dtype=np.float32) + 0.5, indexing="ij")
    dr = (rr - np.float32(pose[0])) * np.float32(cell_m)
    dc = (cc - np.float32(pose[1])) * np.float32(cell_m)
    a = np.float32(pose[2])
    fwd = dr * np.sin(a) + dc * np.cos(a)
    right = dr * np.cos(a) - dc * np.sin(a)
    ahead = fwd > 1e-6
    j = np.floor(right / np.where(ahead, fwd, 1) * np.float32(camera.focal_px) + camera.width / 2.0)
    in_view = ahead & (j >= 0) & (j < camera.width)
    out = in_view & (fwd <= limits[np.clip(j, 0, camera.width - 1).astype(np.int64)])
    r, c = int(np.floor(pose[0])), int(np.floor(pose[1]))
    if 0 <= r < H and 0 <= c < W:
        out[r, c] = True
    return out


def project_depth(hits: np.ndarray, seen_free: np.ndarray, depth_m, pose, camera: CameraIntrinsics, *,
                  sensor_range_m: float = 3.0, cell_m: float = 0.05, stride: int = 2, pixel_mask=None,
                  tall_band_m=None):
    """Returns new ``(hits float32[H,W,3], seen_free bool[H,W])``; inputs are not modified.
    ``tall_band_m`` (lo, hi): top-band points count only at those heights."""
    H, W = seen_free.shape
    depth = np.asarray(depth_m, np.float32)
    pose = np.asarray(pose, np.float32)
    valid = valid_depth(depth, pixel_mask)
    row, col, height = world_points(depth, pose, camera, cell_m)
    s = (slice(None, None, stride), slice(None, None, stride))
    keep = valid[s] & (depth[s] <= sensor_range_m)
    if tall_band_m is not None:
        h = height[s]
        keep &= (band(h) < 2) | ((h >= tall_band_m[0]) & (h < tall_band_m[1]))
    r, c, ok = bin_points(row[s], col[s], keep, H, W)
    hits = hits.copy()
    np.add.at(hits, (r, c, band(height[s])[ok]), 1.0)
    limits = column_limits(depth, valid, height, sensor_range_m)
    return hits, seen_free | carve(H, W, pose, limits, camera, cell_m)


def project_masked_depth(mask, depth_m, pose, camera: CameraIntrinsics, map_shape, *, sensor_range_m: float = 3.0,
                         cell_m: float = 0.05, stride: int = 1) -> np.ndarray:
    """float32[H, W] counts of masked depth points per cell (paper Eq. 2)."""
    H, W = map_shape
    depth = np.asarray(depth_m, np.float32)
    row, col, _ = world_points(depth, np.asarray(pose, np.float32), camera, cell_m)
    s = (slice(None, None, stride), slice(None, None, stride))
    keep = valid_depth(depth, mask)[s] & (depth[s] <= sensor_range_m)
    r, c, _ = bin_points(row[s], col[s], keep, H, W)
    out = np.zeros((H, W), np.float32)
    np.add.at(out, (r, c), 1.0)
    return out


def project_depth_counts_only(depth_m, pose, camera: CameraIntrinsics, H: int, W: int, *,
                              sensor_range_m: float = 3.0, cell_m: float = 0.05, stride: int = 2) -> np.ndarray:
    """The original's map builder (Neural-SLAM style): height-band counts only, no carving (speed reference)."""
    depth = np.asarray(depth_m, np.float32)
    row, col, height = world_points(depth, np.asarray(pose, np.float32), camera, cell_m)
    s = (slice(None, None, stride), slice(None, None, stride))
    keep = valid_depth(depth, None)[s] & (depth[s] <= sensor_range_m)
    r, c, ok = bin_points(row[s], col[s], keep, H, W)
    flat = (r * W + c) * 3 + band(height[s])[ok]
    return np.bincount(flat, minlength=H * W * 3).reshape(H, W, 3).astype(np.float32)
