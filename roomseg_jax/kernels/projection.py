"""Depth image + pose -> per-agent 2-D map (height-band point counts and free-space carving).

The map builder of Active Neural SLAM as the paper uses it (Sec. III-A; the authors' released code uses 5 cm cells,
a 3 m sensor range and the height bands below), with two defects of the released code fixed:

* invalid depth (``<= 0``, NaN, inf, or masked out) is *ignored*; it never projects onto the robot's
  own cell;
* free space is carved along every image column's ray up to the column's nearest obstacle point,
  so "explored" means *seen free*, not only "a point landed here" (the floor next to the robot,
  which the camera cannot see, is explored once the robot has looked around).

Geometry (``camera.py``): pixel ``(i, j)`` with planar depth ``z`` metres is the camera-frame point
``(forward, right, up) = z * (1, x_j, y_i)``; its height above the floor is ``height_m + z * y_i``;
on the map it lies at ``pose[:2] + (forward * (sin a, cos a) + right * (cos a, -sin a)) / cell_m``
(``a = pose[2]``), in the cell ``floor`` of that. Height bands: ``< 0.25 m | 0.25-1.5 m | >= 1.5 m``.
A pixel whose depth is beyond ``sensor_range_m`` is not a point (not an obstacle) but still says
"nothing closer": its column is carved up to the range.

Carving (per image column, all columns and rows of the image, ``pixel_mask`` respected): column
``j`` carves the cells whose centre lies in the column's angular sector, in front of the camera, at
a forward distance ``<= limit_j``: the smallest over columns ``j-1, j, j+1`` of each column's
nearest planar depth of its obstacle-band points (0.25-1.5 m), ``sensor_range_m`` for a column with
a valid pixel but no obstacle point in range, 0 (nothing) for a column without a valid pixel. (The
minimum over neighbours keeps a sector from carving past a grazing wall or a jamb that its
centre ray misses.) The robot's own cell is
carved too (the robot stands on it). Points in the low band (floor, < 25 cm) and the high band
(lintels, ceiling) do not stop the carving.

Speed: a frame changes only cells in its view triangle (``fwd <= range``, ``|right| < fwd *
tan(hfov/2)``), so carving is computed on that triangle's bounding box in a static square window
(``map_window``: 126 cells at 3 m, 90 deg), cut with ``dynamic_slice`` and written back with
``dynamic_update_slice`` (in place when the map is donated); the full map is never traversed.
``project_into_window`` does points and carving on windows the caller cuts (the environment).
"""

from __future__ import annotations

import math

import chex
import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.kernels.camera import CameraIntrinsics

BAND_EDGES_M = (0.25, 1.5)   # height-band edges above the floor, metres: [<0.25 | 0.25-1.5 | >=1.5]
OBSTACLE_BAND = 1            # the band that makes a cell an obstacle (original: 25-150 cm)
TOP_BAND = 2                 # the band above it (``tall_band_m`` narrows it to what reaches the ceiling)


@chex.dataclass
class AgentMap:
    """One agent's accumulated map (batch with a leading axis ``B``)."""

    hits: chex.Array        # float32[H, W, 3]: depth points per cell and height band (<0.25, 0.25-1.5, >=1.5 m)
    seen_free: chex.Array   # bool[H, W]: cells carved free along a depth ray up to its hit


def init_agent_map(H: int, W: int) -> AgentMap:
    """An empty ``H x W`` map: no points, nothing seen."""
    if H <= 0 or W <= 0:
        raise ValueError(f"init_agent_map: map size must be positive, got {H}x{W}")
    return AgentMap(hits=jnp.zeros((H, W, 3), jnp.float32), seen_free=jnp.zeros((H, W), bool))


def obstacle_map(amap: AgentMap, min_hits: int = 1) -> jax.Array:
    """bool[H, W]: cells with at least ``min_hits`` points in the obstacle band (25-150 cm)."""
    return amap.hits[..., OBSTACLE_BAND] >= min_hits


def explored_map(amap: AgentMap) -> jax.Array:
    """bool[H, W]: cells that received any point or were carved free."""
    h = amap.hits                 # three band adds: XLA:CPU's reduction over a minor axis of 3 is slow
    return amap.seen_free | ((h[..., 0] + h[..., 1] + h[..., 2]) > 0)


def free_map(amap: AgentMap, min_hits: int = 1) -> jax.Array:
    """bool[H, W]: cells seen free and not obstacles."""
    return amap.seen_free & ~obstacle_map(amap, min_hits)


# ----------------------------------------------------------------------------- input checks

def _check_inputs(fn: str, depth_m, pose, camera, pixel_mask=None) -> None:
    """Raises a clear error on wrong types / shapes (static information, so it works under jit)."""
    if not isinstance(camera, CameraIntrinsics):
        raise TypeError(f"{fn}: camera must be a CameraIntrinsics, got {type(camera).__name__}")
    want = (camera.height, camera.width)
    if jnp.shape(depth_m) != want:
        raise ValueError(f"{fn}: depth_m must have shape (h, w) = {want} of the camera, got {jnp.shape(depth_m)}")
    if not jnp.issubdtype(jnp.result_type(depth_m), jnp.floating):
        raise TypeError(f"{fn}: depth_m must be floating point metres, got dtype {jnp.result_type(depth_m)}")
    if jnp.shape(pose) != (3,):
        raise ValueError(f"{fn}: pose must be float[3] (row, col, heading), got shape {jnp.shape(pose)}")
    if pixel_mask is not None:
        if jnp.shape(pixel_mask) != want:
            raise ValueError(f"{fn}: mask must have shape {want}, got {jnp.shape(pixel_mask)}")
        if jnp.result_type(pixel_mask) != jnp.bool_:
            raise TypeError(f"{fn}: mask must be bool, got dtype {jnp.result_type(pixel_mask)}")


def _check_params(fn: str, sensor_range_m: float, cell_m: float, stride: int) -> None:
    if not (sensor_range_m > 0 and cell_m > 0):
        raise ValueError(f"{fn}: sensor_range_m and cell_m must be positive, got {sensor_range_m}, {cell_m}")
    if int(stride) != stride or stride < 1:
        raise ValueError(f"{fn}: stride must be a positive integer, got {stride}")


# ----------------------------------------------------------------------------- geometry

def _valid_depth(depth_m, pixel_mask):
    """bool[h, w]: finite, positive depth (and inside the mask)."""
    ok = jnp.isfinite(depth_m) & (depth_m > 0)
    return ok if pixel_mask is None else ok & pixel_mask


def _world_points(depth_m, pose, camera: CameraIntrinsics, cell_m: float):
    """(row_cells, col_cells, height_m), each float32 of the image's shape: every pixel's point."""
    z = depth_m.astype(jnp.float32)
    xs = jnp.asarray(camera.column_tangents())[None, :]
    ys = jnp.asarray(camera.row_tangents())[:, None]
    fwd, right = z, z * xs
    height = camera.height_m + z * ys
    s, c = jnp.sin(pose[2]), jnp.cos(pose[2])
    row = pose[0] + (fwd * s + right * c) / cell_m
    col = pose[1] + (fwd * c - right * s) / cell_m
    return row, col, height


def _band(height_m):
    """int32: height band index 0, 1, 2 of each point."""
    return (height_m >= BAND_EDGES_M[0]).astype(jnp.int32) + (height_m >= BAND_EDGES_M[1]).astype(jnp.int32)


def _flat_cells(row, col, keep, H: int, W: int, shift=(0, 0)):
    """int32 flat index ``r * W + c`` of each point, or ``H * W`` (dropped) where not kept / off the
    map; ``shift`` (int cells) is subtracted from the cell indices (a window's top-left cell)."""
    r = jnp.floor(row).astype(jnp.int32) - shift[0]
    c = jnp.floor(col).astype(jnp.int32) - shift[1]
    inside = keep & (r >= 0) & (r < H) & (c >= 0) & (c < W) & jnp.isfinite(row) & jnp.isfinite(col)
    return jnp.where(inside, r * W + c, H * W)


def _column_limits(depth_m, valid, height_m, sensor_range_m: float):
    """float32[w]: how far (planar depth, metres) each image column carves free space."""
    in_range = valid & (depth_m <= sensor_range_m)
    obstacle = in_range & (_band(height_m) == OBSTACLE_BAND)
    nearest = jnp.min(jnp.where(obstacle, depth_m, jnp.float32(sensor_range_m)), axis=0)
    limit = jnp.where(jnp.any(valid, axis=0), nearest, jnp.float32(0.0))
    # a column's sector is ~1 degree wide: at grazing walls and at jambs its centre ray sees deeper
    # than the sector's near edge, so a cell is carved only as far as its neighbours also see
    pad = jnp.full((1,), jnp.inf, jnp.float32)
    return jnp.minimum(limit, jnp.minimum(jnp.concatenate([pad, limit[:-1]]), jnp.concatenate([limit[1:], pad])))


def _view_triangle(camera: CameraIntrinsics, sensor_range_m: float, cell_m: float):
    """(range, half-width) in cells of the triangle every changed cell lies in: ``0 < fwd <= range``
    and ``|right| < fwd * tan(hfov / 2)`` (points: depth <= range, pixel tangents inside the view;
    carving: limits <= range, cell centres inside a column's sector)."""
    t = (camera.width / 2.0) / camera.focal_px
    return sensor_range_m / cell_m, t * sensor_range_m / cell_m


def window_size(camera: CameraIntrinsics, sensor_range_m: float, cell_m: float) -> int:
    """Side (cells) of the square ``map_window``: the view triangle's extent along a map axis is at most
    ``max(2 * half-width, |far corner|)`` at any heading, +6 cells for flooring and rounding."""
    far, half = _view_triangle(camera, sensor_range_m, cell_m)
    return int(math.ceil(max(2.0 * half, math.hypot(far, half)))) + 6


def map_window(pose, map_shape: tuple[int, int], camera: CameraIntrinsics, sensor_range_m: float, cell_m: float):
    """The square of the map that one frame at ``pose`` can change (points and carving): the bounding
    box of the view triangle at the pose's heading, in a static square of ``window_size`` cells kept
    on the map. Returns ``(r0, c0)`` int32[] (dynamic top-left cell) and ``(rows, cols)`` (static)."""
    H, W = map_shape
    size = window_size(camera, sensor_range_m, cell_m)
    rows, cols = min(size, H), min(size, W)
    far, half = _view_triangle(camera, sensor_range_m, cell_m)
    s, c = jnp.sin(pose[2]), jnp.cos(pose[2])
    corner_r = (far * s + half * c, far * s - half * c)      # the far corners, cells from the camera
    corner_c = (far * c - half * s, far * c + half * s)
    low_r = jnp.minimum(0.0, jnp.minimum(*corner_r))
    low_c = jnp.minimum(0.0, jnp.minimum(*corner_c))
    r0 = jnp.clip(jnp.floor(pose[0] + low_r).astype(jnp.int32) - 2, 0, H - rows)
    c0 = jnp.clip(jnp.floor(pose[1] + low_c).astype(jnp.int32) - 2, 0, W - cols)
    return (r0, c0), (rows, cols)


def _carve(seen_free, origin, pose, limits, camera: CameraIntrinsics, cell_m: float):
    """bool[rows, cols]: the window ``seen_free`` (its top-left map cell at ``origin``) OR the cells
    carved by the column limits."""
    Sr, Sc = seen_free.shape
    r0, c0 = origin
    rr = r0 + jnp.arange(Sr, dtype=jnp.int32)[:, None]
    cc = c0 + jnp.arange(Sc, dtype=jnp.int32)[None, :]
    dr = (rr.astype(jnp.float32) + 0.5 - pose[0]) * cell_m
    dc = (cc.astype(jnp.float32) + 0.5 - pose[1]) * cell_m
    s, c = jnp.sin(pose[2]), jnp.cos(pose[2])
    fwd = dr * s + dc * c
    right = dr * c - dc * s
    ahead = fwd > 1e-6
    x = right / jnp.where(ahead, fwd, 1.0)
    j = jnp.floor(x * camera.focal_px + camera.width / 2.0)
    in_view = ahead & (j >= 0) & (j < camera.width)
    limit = limits[jnp.clip(j, 0, camera.width - 1).astype(jnp.int32)]
    carved = in_view & (fwd <= limit)
    own = (jnp.floor(pose[0]).astype(jnp.int32) == rr) & (jnp.floor(pose[1]).astype(jnp.int32) == cc)
    return seen_free | carved | own


def frame_geometry(depth_m, pose, camera: CameraIntrinsics, cell_m: float = 0.05):
    """(depth float32[h, w], row, col, height): the frame's points, computed once for every map."""
    depth = jnp.asarray(depth_m, jnp.float32)
    return (depth,) + _world_points(depth, pose, camera, cell_m)


def _add_points(hits, origin, map_shape: tuple[int, int], geometry, valid, *, sensor_range_m: float, stride: int,
                tall_band_m=None):
    """float32[rows, cols, 3]: ``hits`` (the map, or its window whose top-left is map cell ``origin``)
    plus the frame's points in range (every ``stride``-th pixel row and column). ``tall_band_m``
    (lo, hi) metres, both >= the top band's edge: the top band counts only points of that height."""
    H, W = map_shape
    Sr, Sc, n_bands = hits.shape
    depth, row, col, height = geometry
    sub = (slice(None, None, stride), slice(None, None, stride))
    keep = valid[sub] & (depth[sub] <= sensor_range_m)
    r = jnp.floor(row[sub]).astype(jnp.int32)
    c = jnp.floor(col[sub]).astype(jnp.int32)
    lr, lc = r - origin[0], c - origin[1]          # integer offsets: the same cells as on the full map
    inside = (keep & (r >= 0) & (r < H) & (c >= 0) & (c < W) & jnp.isfinite(row[sub]) & jnp.isfinite(col[sub])
              & (lr >= 0) & (lr < Sr) & (lc >= 0) & (lc < Sc))
    band = _band(height[sub])
    if tall_band_m is not None:
        h = height[sub]
        inside &= (band < TOP_BAND) | ((h >= tall_band_m[0]) & (h < tall_band_m[1]))
    idx = jnp.where(inside, (lr * Sc + lc) * n_bands + band, Sr * Sc * n_bands).ravel()
    return hits.reshape(-1).at[idx].add(1.0, mode="drop").reshape(Sr, Sc, n_bands)


def project_into_window(window: AgentMap, origin, map_shape: tuple[int, int], geometry, pose,
                        camera: CameraIntrinsics, *, sensor_range_m: float, cell_m: float, stride: int,
                        pixel_mask=None, tall_band_m=None) -> AgentMap:
    """``project_depth`` on the window of a map at ``map_window``: the same points and carving.

    window: ``AgentMap`` of the window (hits float32[rows, cols, 3], seen_free bool[rows, cols]) whose
    top-left cell is map cell ``origin`` (int32 row, col) of a map of static ``map_shape``;
    geometry: ``frame_geometry`` of the frame (shared by several maps of one frame)."""
    valid = _valid_depth(geometry[0], pixel_mask)
    hits = _add_points(window.hits, origin, map_shape, geometry, valid, sensor_range_m=sensor_range_m, stride=stride,
                       tall_band_m=tall_band_m)
    limits = _column_limits(geometry[0], valid, geometry[3], sensor_range_m)
    return AgentMap(hits=hits, seen_free=_carve(window.seen_free, origin, pose, limits, camera, cell_m))


def project_into_windows(windows: AgentMap, origins, map_shape: tuple[int, int], geometry, poses,
                         camera: CameraIntrinsics, *, sensor_range_m: float, cell_m: float, stride: int,
                         pixel_mask=None, tall_band_m=None) -> AgentMap:
    """``project_into_window`` over a batch of B windows (leading axis B on ``windows``, ``origins``
    (int32[B] rows, int32[B] cols), ``geometry`` and ``poses``); the same result as vmapping it.

    Staged for XLA:CPU: points and column limits vmapped (a scatter and a reduction), carving one
    window at a time (``lax.map``) with its limits already in memory: vmapped, its per-cell lookup
    of the limits is a slower batched gather; in one per-window body XLA fuses the limits'
    reduction into that lookup."""
    valid = jax.vmap(lambda g: _valid_depth(g[0], pixel_mask))(geometry)
    hits = jax.vmap(lambda h, r0, c0, g, v: _add_points(h, (r0, c0), map_shape, g, v, sensor_range_m=sensor_range_m,
                                                        stride=stride, tall_band_m=tall_band_m))(
        windows.hits, *origins, geometry, valid)
    limits = jax.vmap(lambda g, v: _column_limits(g[0], v, g[3], sensor_range_m))(geometry, valid)
    seen_free = jax.lax.map(lambda a: _carve(a[0], (a[1], a[2]), a[3], a[4], camera, cell_m),
                            (windows.seen_free, *origins, poses, limits))
    return AgentMap(hits=hits, seen_free=seen_free)


def slice_window(amap: AgentMap, origin, size: tuple[int, int]) -> AgentMap:
    """The ``size`` window of ``amap`` at ``origin`` (row, col); ``origin`` may start with indices into
    leading batch axes of the map (``(b, row, col)`` picks agent ``b``'s window)."""
    ones = (1,) * (len(origin) - 2)
    n_bands = amap.hits.shape[-1]
    return AgentMap(hits=jax.lax.dynamic_slice(amap.hits, (*origin, 0), ones + size + (n_bands,)).reshape(size + (n_bands,)),
                    seen_free=jax.lax.dynamic_slice(amap.seen_free, tuple(origin), ones + size).reshape(size))


def update_window(amap: AgentMap, window: AgentMap, origin) -> AgentMap:
    """``amap`` with the window at ``origin`` (as in ``slice_window``) replaced: in place when the
    map's buffer is donated or carried by a loop (a copy of the window, never of the map)."""
    ones = (1,) * (len(origin) - 2)
    return AgentMap(hits=jax.lax.dynamic_update_slice(amap.hits, window.hits.reshape(ones + window.hits.shape), (*origin, 0)),
                    seen_free=jax.lax.dynamic_update_slice(amap.seen_free, window.seen_free.reshape(ones + window.seen_free.shape),
                                                           tuple(origin)))


# ----------------------------------------------------------------------------- public kernels

def project_depth(amap: AgentMap, depth_m, pose, camera: CameraIntrinsics, *, sensor_range_m: float = 3.0,
                  cell_m: float = 0.05, stride: int = 2, pixel_mask=None, tall_band_m=None) -> AgentMap:
    """Adds one depth frame to an agent's map (paper Sec. III-A map building; module docstring).

    Args:
      amap: the agent's map, ``hits float32[H, W, 3]``, ``seen_free bool[H, W]``.
      depth_m: float32[h, w], planar depth in metres; ``<= 0``, NaN or inf = invalid (ignored).
      pose: float32[3], ``(row, col, heading)`` of the camera in cells and radians.
      camera: static ``CameraIntrinsics`` (``h x w`` must match ``depth_m``).
      sensor_range_m: depth beyond this is no point, but carves free space up to it.
      cell_m: map cell size in metres.
      stride: every ``stride``-th pixel row and column becomes a point (carving uses all pixels).
      pixel_mask: optional bool[h, w]; pixels outside it are invalid (for points and carving).
      tall_band_m: optional static (lo, hi) metres, ``BAND_EDGES_M[1] <= lo < hi``: the top band
        counts only points of that height (above any furniture, under any ceiling: what reaches the
        ceiling, ``sim.env``'s wall map).

    Returns:
      The updated ``AgentMap`` (points added to ``hits``; carved cells OR-ed into ``seen_free``).

    Speed: donate the map where the caller is jitted (``jax.jit(step, donate_argnums=...)``);
    otherwise XLA copies every ``hits`` grid per call (480x480x3 float32 = 2.8 MB a map;
    docs/DECISIONS.md 1.5).
    """
    _check_inputs("project_depth", depth_m, pose, camera, pixel_mask)
    _check_params("project_depth", sensor_range_m, cell_m, stride)
    if tall_band_m is not None and not (len(tall_band_m) == 2 and BAND_EDGES_M[1] <= tall_band_m[0] < tall_band_m[1]):
        raise ValueError(f"project_depth: tall_band_m must be (lo, hi) with {BAND_EDGES_M[1]} <= lo < hi metres, "
                         f"got {tall_band_m}")
    if amap.hits.ndim != 3 or amap.hits.shape[-1] != 3 or amap.seen_free.shape != amap.hits.shape[:2]:
        raise ValueError(f"project_depth: amap must hold hits[H, W, 3] and seen_free[H, W], got "
                         f"{amap.hits.shape} and {amap.seen_free.shape} (vmap over a batch of maps)")
    pose = jnp.asarray(pose, jnp.float32)
    shape = amap.seen_free.shape
    geometry = frame_geometry(depth_m, pose, camera, cell_m)
    valid = _valid_depth(geometry[0], pixel_mask)
    # points go straight into the full map (a scatter of the points only, cheap under vmap too);
    # carving is evaluated on the window of the map the frame can reach (map_window), written back
    hits = _add_points(amap.hits, (0, 0), shape, geometry, valid, sensor_range_m=sensor_range_m, stride=stride,
                       tall_band_m=tall_band_m)
    origin, size = map_window(pose, shape, camera, sensor_range_m, cell_m)
    limits = _column_limits(geometry[0], valid, geometry[3], sensor_range_m)
    carved = _carve(jax.lax.dynamic_slice(amap.seen_free, origin, size), origin, pose, limits, camera, cell_m)
    return AgentMap(hits=hits, seen_free=jax.lax.dynamic_update_slice(amap.seen_free, carved, origin))


def project_masked_depth(mask, depth_m, pose, camera: CameraIntrinsics, map_shape: tuple[int, int], *,
                         sensor_range_m: float = 3.0, cell_m: float = 0.05, stride: int = 1,
                         origin=None) -> jax.Array:
    """Paper Eq. 2: detection mask x depth -> points per map cell, all heights.

    Args:
      mask: bool[h, w], the detection's pixels; pixels outside it are *invalid* (not zero depth).
      depth_m: float32[h, w] planar depth in metres (``<= 0``, NaN, inf or beyond range: no point).
      pose: float32[3] ``(row, col, heading)`` in cells and radians.
      camera: static ``CameraIntrinsics``.
      map_shape: static ``(H, W)`` of the output map.
      origin: int32[2] ``(row, col)`` of the map cell at the output's top left (default ``(0, 0)``):
        the output is the window ``[origin, origin + map_shape)`` of a larger map, with the same
        counts there as the whole map's (points are binned to map cells first, then shifted).

    Returns:
      float32[H, W]: the number of masked depth points that fall in each cell.
    """
    _check_inputs("project_masked_depth", depth_m, pose, camera, mask)
    _check_params("project_masked_depth", sensor_range_m, cell_m, stride)
    H, W = (int(v) for v in map_shape)
    if H <= 0 or W <= 0:
        raise ValueError(f"project_masked_depth: map_shape must be positive, got {map_shape}")
    depth = jnp.asarray(depth_m, jnp.float32)
    row, col, _ = _world_points(depth, jnp.asarray(pose, jnp.float32), camera, cell_m)
    sub = (slice(None, None, stride), slice(None, None, stride))
    keep = _valid_depth(depth, mask)[sub] & (depth[sub] <= sensor_range_m)
    shift = (0, 0) if origin is None else (jnp.asarray(origin, jnp.int32)[0], jnp.asarray(origin, jnp.int32)[1])
    flat = _flat_cells(row[sub], col[sub], keep, H, W, shift).ravel()
    return jnp.zeros(H * W, jnp.float32).at[flat].add(1.0, mode="drop").reshape(H, W)


def check_depth_values(depth_m) -> None:
    """Host helper: raises ``ValueError`` if a *concrete* depth image holds NaN or negative values.

    The kernels themselves treat such pixels as invalid (documented, tested); call this at a data
    boundary where NaN or negative depth means a broken sensor or loader.
    """
    d = np.asarray(depth_m)
    n_nan, n_neg = int(np.isnan(d).sum()), int((d < 0).sum())
    if n_nan or n_neg:
        raise ValueError(f"depth image has {n_nan} NaN and {n_neg} negative values (expected finite metres >= 0)")
