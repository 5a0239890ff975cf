"""2.5-D egocentric RGB-D renderer with per-pixel surface ids (stands in for Habitat's sensors).

Geometry (per column, exact): image column ``j`` looks along the map direction
``a_j = heading + atan(x_j)`` (camera.py). Its 2-D ray is traversed cell by cell, exactly: one
step per cell along the ray's major axis visits one or two cells (closed form, no loop carry), in
chunks of ``_CHUNK`` steps inside a ``while_loop`` that stops once every column is resolved (a
full-height wall ends a column). Event ``k`` (a visited cell) spans planar depths ``[z_in, z_out]``.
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
from typing import Callable, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np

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


_CHUNK = 4           # major-axis steps per while_loop iteration (the fastest of 4, 8, 16 on CPU)
_INDEX_LIMIT = 2 ** 31   # cells of a scene batch that int32 flat indices can address (render_batch)


def n_major_steps(camera: CameraIntrinsics, cell_m: float) -> int:
    """Major-axis steps that cover ``max_depth_m`` of planar depth in every column."""
    x_max = float(abs(camera.column_tangents()).max())
    horizontal_cells = camera.max_depth_m / cell_m * math.sqrt(1.0 + x_max * x_max)
    return int(math.ceil(horizontal_cells)) + 2


def _hash01(a: chex.Array, b: chex.Array, c: chex.Array) -> chex.Array:
    """Deterministic per-integer-triple pseudo-random value in [0, 1) (integer hash)."""
    x = (a.astype(jnp.uint32) * jnp.uint32(0x8DA6B343)) ^ (b.astype(jnp.uint32) * jnp.uint32(0xD8163841)) \
        ^ (c.astype(jnp.uint32) * jnp.uint32(0xCB1AB31F))
    x = x ^ (x >> 13)
    x = x * jnp.uint32(0x5BD1E995)
    x = x ^ (x >> 15)
    return (x >> 8).astype(jnp.float32) / float(1 << 24)


class _Rays(NamedTuple):
    """Per-column ray constants, float32[w] (major axis u, minor axis v)."""

    col_major: chex.Array  # bool: |d_col| >= |d_row|
    u0: chex.Array
    v0: chex.Array
    dv: chex.Array         # minor-axis step per cell of ray length
    su: chex.Array         # +-1 along the major axis
    inv_u: chex.Array      # ray length per major-axis cell
    first_u: chex.Array    # ray length to the first major-axis boundary


@functools.lru_cache(maxsize=8)
def _noise_pattern(camera: CameraIntrinsics) -> np.ndarray:
    """float32[2, h, w] fixed uniform noise images in [-0.5, 0.5) (mixed per view by the pose)."""
    return np.random.default_rng(0).uniform(-0.5, 0.5, (2, camera.height, camera.width)).astype(np.float32)


def _rays(origin: chex.Array, d_row: chex.Array, d_col: chex.Array) -> _Rays:
    col_major = jnp.abs(d_col) >= jnp.abs(d_row)
    u0 = jnp.where(col_major, origin[1], origin[0])
    du = jnp.where(col_major, d_col, d_row)
    inv_u = 1.0 / jnp.maximum(jnp.abs(du), 1e-9)
    first_u = jnp.where(du >= 0, jnp.floor(u0) + 1.0 - u0, u0 - jnp.floor(u0)) * inv_u
    return _Rays(col_major, u0, jnp.where(col_major, origin[0], origin[1]), jnp.where(col_major, d_row, d_col),
                 jnp.where(du >= 0, 1.0, -1.0), inv_u, first_u)


def _step_cells(rays: _Rays, k: chex.Array):
    """Both cells visited at major step ``k`` (float32[..., w]) of each column.

    Returns (row_a, col_a, t_a_in, t_a_out), (row_b, col_b, t_b_in, t_b_out) in cells of ray length
    (cell b is empty, t_b_out == t_b_in, when the step crosses no minor boundary) and the entry
    side of cell a (0: a row boundary, 1: a column boundary; cell b has the other one)."""
    t_enter = jnp.where(k == 0, 0.0, rays.first_u + (k - 1.0) * rays.inv_u)
    t_exit = rays.first_u + k * rays.inv_u
    iu = jnp.floor(rays.u0) + rays.su * k
    a_v = jnp.floor(rays.v0 + t_enter * rays.dv)
    b_v = jnp.floor(rays.v0 + t_exit * rays.dv - 1e-6 * jnp.sign(rays.dv))   # the cell just before the exit
    b_v = jnp.clip(b_v, a_v - 1.0, a_v + 1.0)
    crosses = b_v != a_v
    t_cross = jnp.where(crosses, (jnp.maximum(a_v, b_v) - rays.v0) / jnp.where(rays.dv == 0, 1e-9, rays.dv), t_exit)
    t_cross = jnp.clip(t_cross, t_enter, t_exit)
    iu = iu.astype(jnp.int32)
    a_v, b_v = a_v.astype(jnp.int32), b_v.astype(jnp.int32)
    rc = lambda v: (jnp.where(rays.col_major, v, iu), jnp.where(rays.col_major, iu, v))  # noqa: E731
    side_a = jnp.where(rays.col_major, 1, 0)
    return (*rc(a_v), t_enter, t_cross), (*rc(b_v), t_cross, jnp.where(crosses, t_exit, t_cross)), side_a


def _cell_index(shape: tuple[int, int], row: chex.Array, col: chex.Array) -> chex.Array:
    """int32 flat index ``row * W + col`` of cells of a grid ``shape = (H, W)``; ``H * W`` for cells off it."""
    H, W = shape
    inside = (row >= 0) & (row < H) & (col >= 0) & (col < W)
    return jnp.where(inside, row * W + col, H * W)


class _CellTables(NamedTuple):
    """Per-cell lookups of one scene by flat index ``row * W + col``; the index ``H * W`` (cells off
    the grid) reads as a floor-to-ceiling wall of surface NO_SURFACE. They gather from the scenes'
    own arrays (flattened views of all scenes of a batch, the scene's cells from ``offset`` on):
    nothing is built over the whole grid per frame, whose cost grew with the building, and no
    scene is sliced out of a batch (a copy of its grids per frame: docs/DECISIONS.md 8.16)."""

    top: chex.Array       # float32[N * H * W] (N scenes)
    bottom: chex.Array    # float32[N * H * W]
    cells: chex.Array     # int32[N * H * W] surface rows
    floor: chex.Array     # int32[N * H * W] floor surface rows
    offset: chex.Array    # int32[] the scene's first cell: scene index * H * W
    ceiling: chex.Array   # float32[]
    shape: tuple          # (H, W), static

    def _at(self, flat):
        """(inside, index): the cell is on the grid; its index in the flattened batch."""
        n = self.shape[0] * self.shape[1]
        return flat < n, self.offset + jnp.minimum(flat, n - 1)

    def height(self, flat: chex.Array) -> chex.Array:
        """One number per cell: ``top`` of standing cells (0: empty), ``-bottom`` of hanging cells
        (their top is the ceiling, by the scene rule); the ceiling off the grid."""
        inside, i = self._at(flat)
        bottom = self.bottom[i]
        return jnp.where(inside, jnp.where(bottom > 0, -bottom, self.top[i]), self.ceiling)

    def surface(self, flat: chex.Array) -> chex.Array:
        inside, i = self._at(flat)
        return jnp.where(inside, self.cells[i], NO_SURFACE)

    def floor_surface(self, flat: chex.Array) -> chex.Array:
        """The floor's surface row under on-grid cells ``flat``."""
        return self.floor[self.offset + flat]


def _cell_tables(arrays: RenderArrays, scene: chex.Array | None = None) -> _CellTables:
    """The lookups of one scene (``arrays`` [H, W]), or of scene ``scene`` (int32[]) of a batch
    (``arrays`` [N, H, W])."""
    H, W = arrays.top_m.shape[-2:]
    if scene is None:
        offset, ceiling = jnp.int32(0), arrays.ceiling_m
    else:
        offset, ceiling = scene.astype(jnp.int32) * (H * W), arrays.ceiling_m[scene]
    return _CellTables(arrays.top_m.reshape(-1), arrays.bottom_m.reshape(-1), arrays.surface.reshape(-1),
                       arrays.floor_surface.reshape(-1), offset, ceiling, (H, W))


def _blocking(tables: _CellTables, ceiling, z_per_cell, h_cam: float, flat, t_in, t_out):
    """hi, lo and z_in of events: standing cells block rows with tangent <= hi, hanging ones rows >= lo.
    ``tables``: the cells' height codes (``_CellTables.height``; a floor-to-ceiling wall off the grid)."""
    v = tables.height(flat)
    v = jnp.where(t_out > t_in, v, 0.0)                       # empty second cells block nothing
    z_in = jnp.maximum(t_in * z_per_cell, 1e-6)
    z_out = jnp.maximum(t_out * z_per_cell, 1e-6)
    standing = v > 0.0
    hanging = (v < 0.0) | (v >= ceiling - 1e-4)
    top, bottom = v, jnp.maximum(-v, 0.0)
    hi = jnp.where(standing, (top - h_cam) / jnp.where(top >= h_cam, z_in, z_out), -_FAR)
    lo = jnp.where(hanging, (bottom - h_cam) / jnp.where(bottom <= h_cam, z_in, z_out), _FAR)
    return hi, lo, z_in


def _running(values, start, op):
    """Running ``op`` (max / min) down the rows of values [n, w], starting from ``start`` [w]
    (a plain sequence of elementwise ops: it fuses with its producers, unlike lax.cummax)."""
    out = []
    for row in values:
        start = op(start, row)
        out.append(start)
    return jnp.stack(out)


def _running_bounds(arrays: RenderArrays, tables: _CellTables, rays: _Rays, z_per_cell, camera: CameraIntrinsics, cell_m: float):
    """Per column, over its events in ray order, float32[E, w]: the running max of hi, the running
    min of lo, each event's entry depth z_in, and int32[E, w] ``code = 2 * flat cell index + side``.

    Chunks of ``_CHUNK`` major steps; stops when every column is resolved: its running max of hi
    reaches the tangent of the ceiling at the current depth (a full-height wall), or max depth.
    The loop carries one buffer float32[4, E, w] (the code bit-cast, one in-place update per
    iteration) and its own "go on" flag, computed with the chunk."""
    n_chunks = -(-n_major_steps(camera, cell_m) // _CHUNK)
    w = z_per_cell.shape[0]
    n_ev = 2 * _CHUNK
    lift = arrays.ceiling_m - camera.height_m
    step = jnp.arange(_CHUNK, dtype=jnp.float32)[:, None]

    def go_on(i, cur_hi):
        z_cur = jnp.maximum(rays.first_u + (i * _CHUNK - 1.0) * rays.inv_u, 0.0) * z_per_cell
        done = (cur_hi * z_cur >= lift) | (z_cur > camera.max_depth_m)
        return (i < n_chunks) & ~jnp.all(done)

    def body(c):
        i, buf, cur_hi, cur_lo, _ = c
        (ra, ca, ta, ua), (rb, cb, tb, ub), side_a = _step_cells(rays, step + (i * _CHUNK).astype(jnp.float32))
        pair = lambda a, b: jnp.stack([a, b], axis=1).reshape(n_ev, w)  # noqa: E731  ray order: a, b
        flat = pair(_cell_index(tables.shape, ra, ca), _cell_index(tables.shape, rb, cb))
        hi, lo, z_in = _blocking(tables, arrays.ceiling_m, z_per_cell, camera.height_m, flat, pair(ta, tb), pair(ua, ub))
        hi, lo = _running(hi, cur_hi, jnp.maximum), _running(lo, cur_lo, jnp.minimum)
        code = 2 * flat + pair(jnp.broadcast_to(side_a, ra.shape), jnp.broadcast_to(1 - side_a, rb.shape))
        update = jnp.stack([hi, lo, z_in, jax.lax.bitcast_convert_type(code.astype(jnp.int32), jnp.float32)])
        return (i + 1, jax.lax.dynamic_update_slice(buf, update, (0, i * n_ev, 0)), hi[-1], lo[-1],
                go_on(i + 1, hi[-1]))

    E = n_chunks * n_ev
    init_hi, init_lo = jnp.full((w,), -_FAR), jnp.full((w,), _FAR)
    init = (jnp.int32(0), jnp.zeros((4, E, w)), init_hi, init_lo, go_on(jnp.int32(0), init_hi))
    n_done, buf, last_hi, last_lo, _ = jax.lax.while_loop(lambda c: c[-1], body, init)
    unvisited = jnp.arange(E)[:, None] >= n_done * n_ev      # keep the arrays monotone (no hit there)
    code = jax.lax.bitcast_convert_type(buf[3], jnp.int32)
    return jnp.where(unvisited, last_hi, buf[0]), jnp.where(unvisited, last_lo, buf[1]), buf[2], code


def _count_below(arrays_and_queries) -> list:
    """int32[n, w] per (a, q) pair: per column, how many of the values of a float32[E, w]
    (ascending down each column) are < q float32[n, 1] (``searchsorted(side="left")``).

    A branchless binary search on the flat arrays, log2(E) gather-compare steps, all pairs in one
    ``fori_loop`` (its carry is what keeps XLA from fusing, and so repeating, the steps into every
    consumer of the result); faster on CPU than a vmapped ``jnp.searchsorted``."""
    n_ev, w = arrays_and_queries[0][0].shape
    col = jnp.arange(w)[None, :]
    n_steps = n_ev.bit_length()

    def body(i, ks):
        step = jnp.left_shift(1, n_steps - 1 - i)
        out = []
        for (a, q), k in zip(arrays_and_queries, ks):         # invariant: a[k - 1] < q
            cand = k + step
            below = a.reshape(-1)[jnp.minimum(cand - 1, n_ev - 1) * w + col] < q
            out.append(jnp.where((cand <= n_ev) & below, cand, k))
        return out

    return jax.lax.fori_loop(0, n_steps, body, [jnp.zeros((q.shape[0], w), jnp.int32) for _, q in arrays_and_queries])


def _first_hits(run_hi: chex.Array, run_lo: chex.Array, y: np.ndarray):
    """First event per column with running max of hi >= y (every row) and with running min of lo
    <= y (rows above the horizon only: hanging cells start above the camera).

    run_hi, run_lo: float32[E, w]; y: float32[h] row tangents (descending). Returns int32[h, w]
    and int32[n_up, w] for the n_up rows above the horizon (E: no hit)."""
    n_up = int((y > 0).sum())
    k_std, k_hang = _count_below([(run_hi, jnp.asarray(y)[:, None]), (-run_lo, -jnp.asarray(y[:n_up])[:, None])])
    return k_std, k_hang


@functools.partial(jax.jit, static_argnames=("camera", "cell_m"))
def render_rgbd(arrays: RenderArrays, pose: chex.Array, camera: CameraIntrinsics = CameraIntrinsics(),
                cell_m: float = 0.05):
    """Renders one egocentric RGB-D frame with surface ids.

    arrays: one scene's ``RenderArrays`` (grid ``[H, W]`` of ``cell_m`` cells).
    pose: float32[3] (row, col, heading) in cells and radians (camera at ``camera.height_m``).
    Returns ``rgb uint8[h, w, 3]``, ``depth float32[h, w]`` (planar z-depth, metres, clipped at
    ``camera.max_depth_m``) and ``surface int32[h, w]`` (surface row hit; the floor's material row
    for floor pixels, ``CEILING_SURFACE`` for the ceiling). Batch with ``jax.vmap`` (any axes: it
    runs as ``render_batch``) or ``render_batch``.
    """
    chex.assert_shape(pose, (3,))
    return _frame_fn(camera, cell_m)(arrays, pose)


@functools.lru_cache(maxsize=16)
def _frame_fn(camera: CameraIntrinsics, cell_m: float):
    """One frame, with a vmap rule: vmapped, it runs as ``render_batch`` (the same bits; vmapping
    the traversal loop itself runs it for the slowest frame)."""

    @jax.custom_batching.custom_vmap
    def frame(arrays, pose):
        z, shade, sid = _stack_halves(*_frame_hits(arrays, _cell_tables(arrays), pose, camera, cell_m))
        return _colour(arrays, pose, z, shade, sid, camera, cell_m), _depth(z, camera), sid

    @frame.def_vmap
    def frame_batched(axis_size, in_batched, arrays, pose):
        arrays_batched, pose_batched = in_batched
        if not pose_batched:
            pose = jnp.broadcast_to(pose, (axis_size,) + pose.shape)
        if any(jax.tree.leaves(arrays_batched)):              # a scene per frame: batch every field
            arrays = jax.tree.map(lambda x, b: x if b else jnp.broadcast_to(x, (axis_size,) + x.shape),
                                  arrays, arrays_batched)
        return render_batch(arrays, pose, camera, cell_m), (True, True, True)

    return frame


class _CameraConstants(NamedTuple):
    """Per-column / per-row constants of a camera, computed on the host once: folded by XLA, the
    same expressions could round differently from one compiled context to another (jit, lax.map,
    vmap), and the frames of ``render_batch`` and ``render_rgbd`` must be bit-identical."""

    atan_x: np.ndarray       # float32[w] column direction relative to the heading, radians
    z_per_cell: np.ndarray   # float32[w] planar metres per cell of ray length
    cells_per_z: np.ndarray  # float32[w] its inverse
    y: np.ndarray            # float32[h, 1] row tangents
    inv_y: np.ndarray        # float32[h, 1] their inverses
    z_floor: np.ndarray      # float32[h, 1] planar depth of the floor (rows below the horizon; else _FAR)


@functools.lru_cache(maxsize=16)
def _camera_constants(camera: CameraIntrinsics, cell_m: float) -> _CameraConstants:
    x, y = camera.column_tangents().astype(np.float64), camera.row_tangents().astype(np.float64)
    f32 = lambda a: np.asarray(a, np.float32)  # noqa: E731
    return _CameraConstants(f32(np.arctan(x)), f32(cell_m / np.sqrt(1.0 + x * x)), f32(np.sqrt(1.0 + x * x) / cell_m),
                            f32(y[:, None]), f32(1.0 / y[:, None]),
                            f32(np.where(y < 0, camera.height_m / -np.minimum(y, -1e-9), _FAR)[:, None]))


def _column_rays(pose: chex.Array, camera: CameraIntrinsics, cell_m: float):
    angle = pose[2] + _camera_constants(camera, cell_m).atan_x
    return jnp.sin(angle), jnp.cos(angle), jnp.asarray(_camera_constants(camera, cell_m).z_per_cell)


def _depth(z: chex.Array, camera: CameraIntrinsics) -> chex.Array:
    return jnp.minimum(z, camera.max_depth_m).astype(jnp.float32)


def _stack_halves(upper, lower, axis: int = 0):
    """(z, shade, surface) of the whole image from those of its rows above / below the horizon."""
    return tuple(jnp.concatenate([u, v], axis=axis) for u, v in zip(upper, lower))


def _frame_hits(arrays: RenderArrays, tables: _CellTables, pose, camera: CameraIntrinsics, cell_m: float):
    """Geometry of a frame: per pixel the planar depth z (float32[h, w], metres, unclipped; >= _FAR:
    nothing), the face shading (float32[h, w]) and the surface row (int32[h, w]).

    Rows below the horizon can only hit a standing cell or the floor, rows above it a standing
    cell, a hanging cell or the ceiling: the two halves are resolved apart (fewer candidates, the
    floor-material lookup only where a floor can be); returned apart, (upper, lower): stacked in
    the frame, XLA fuses their whole computation into the stacking, a scalar loop on CPU."""
    d_row, d_col, z_per_cell = _column_rays(pose, camera, cell_m)
    run_hi, run_lo, z_in_ev, code_ev = _running_bounds(arrays, tables, _rays(pose[:2], d_row, d_col),
                                                       z_per_cell, camera, cell_m)
    k_std, k_hang = _first_hits(run_hi, run_lo, camera.row_tangents())   # [h, w] event indices
    n_up = int((camera.row_tangents() > 0).sum())
    cc = _camera_constants(camera, cell_m)
    up, low = slice(0, n_up), slice(n_up, camera.height)
    ev = _EventTables(tables, z_in_ev, code_ev)
    upper = _surfaces(arrays, tables, camera, cc.y[up], _upper_hits(arrays, camera, ev, cc.inv_y[up], k_std[up], k_hang))
    lower = _surfaces(arrays, tables, camera, cc.y[low], _lower_hits(camera, ev, cc.inv_y[low], cc.z_floor[low], k_std[low]),
                      floor_rays=(pose, d_row, d_col, cc.cells_per_z, cc.z_floor[low]))
    return upper, lower


class _EventTables:
    """Per-pixel lookups of a frame's events (flat [E * w] tables) and of the cells they visit."""

    def __init__(self, tables: _CellTables, z_in_ev, code_ev):
        self.n_ev, self.w = z_in_ev.shape
        self.z_in, self.code = z_in_ev.reshape(-1), code_ev.reshape(-1)
        self.tables = tables

    def hit(self, k_ev):
        """z_in, height code, surface and entry side of event ``k_ev`` int32[n, w] of each column."""
        flat = jnp.minimum(k_ev, self.n_ev - 1) * self.w + jnp.arange(self.w)[None, :]
        code = self.code[flat]
        cell = code >> 1
        return self.z_in[flat], self.tables.height(cell), self.tables.surface(cell), code & 1


class _Hits(NamedTuple):
    """The nearest surface of each pixel of a band of rows, float32 / int32[n, w]."""

    z: chex.Array        # planar depth (metres; >= _FAR: nothing)
    which: chex.Array    # 0 standing cell, 1 hanging cell, 2 floor, 3 ceiling
    z_in: chex.Array     # entry depth of the hit cell (a hit deeper in it is its top / bottom face)
    surface: chex.Array  # surface row of the hit cell
    side: chex.Array     # entry side of the hit cell (0 a row boundary, 1 a column boundary)


def _lower_hits(camera: CameraIntrinsics, ev: _EventTables, inv_y, z_floor, k_std) -> _Hits:
    """Rows looking down (y < 0; inverse tangents and floor depths [n, 1]): the first standing cell
    (its face or top) or the floor."""
    zs_in, top, surf, side = ev.hit(k_std)
    z_std = jnp.where(k_std < ev.n_ev, jnp.maximum(zs_in, (top - camera.height_m) * inv_y), _FAR)
    is_std = z_std <= z_floor                                 # ties: the order of ``which``
    return _Hits(jnp.minimum(z_std, z_floor), jnp.where(is_std, 0, 2), zs_in, surf, side)


def _upper_hits(arrays: RenderArrays, camera: CameraIntrinsics, ev: _EventTables, inv_y, k_std, k_hang) -> _Hits:
    """Rows looking up (y > 0; inverse tangents [n, 1]): the first standing cell's face, a hanging
    cell (face or bottom) or the ceiling."""
    zs_in, _, surf_s, side_s = ev.hit(k_std)
    zh_in, code_h, surf_h, side_h = ev.hit(k_hang)
    z_std = jnp.where(k_std < ev.n_ev, zs_in, _FAR)
    bottom = jnp.maximum(-code_h, 0.0)
    z_hang = jnp.where(k_hang < ev.n_ev, jnp.maximum(zh_in, (bottom - camera.height_m) * inv_y), _FAR)
    z_ceil = (arrays.ceiling_m - camera.height_m) * inv_y
    is_std = z_std <= jnp.minimum(z_hang, z_ceil)
    is_hang = ~is_std & (z_hang <= z_ceil)
    which = jnp.where(is_std, 0, jnp.where(is_hang, 1, 3))
    z = jnp.minimum(z_std, jnp.minimum(z_hang, z_ceil))
    return _Hits(z, which, jnp.where(is_std, zs_in, zh_in), jnp.where(is_std, surf_s, surf_h),
                 jnp.where(is_std, side_s, side_h))


def _surfaces(arrays: RenderArrays, tables: _CellTables, camera: CameraIntrinsics, y, hits: _Hits, floor_rays=None):
    """z float32[n, w], face shading float32[n, w] and surface row int32[n, w] of a band of rows
    (tangents y [n, 1]); ``floor_rays`` (pose and column rays) for rows that can see the floor."""
    H, W = tables.shape
    z, which = hits.z, hits.which
    obj = which <= 1
    hgt = camera.height_m + y * z
    out_of_band = (hgt < arrays.band_m[:, 0][hits.surface]) | (hgt > arrays.band_m[:, 1][hits.surface])
    s_obj = jnp.where(out_of_band, arrays.band_surface[hits.surface], hits.surface)
    if floor_rays is not None:                                # the floor's material under the floor point
        pose, d_row, d_col, cells_per_z, z_floor = floor_rays
        t_floor = z_floor * cells_per_z[None, :]
        cell_r = jnp.clip(jnp.floor(pose[0] + t_floor * d_row[None, :]), 0, H - 1).astype(jnp.int32)
        cell_c = jnp.clip(jnp.floor(pose[1] + t_floor * d_col[None, :]), 0, W - 1).astype(jnp.int32)
        other, other_shade = tables.floor_surface(cell_r * W + cell_c), 0.9
    else:
        other, other_shade = CEILING_SURFACE, 0.97
    sid = jnp.where(obj, s_obj, other)
    sid = jnp.where(z >= _FAR, NO_SURFACE, sid).astype(jnp.int32)
    face_in = z <= hits.z_in + 1e-6
    vertical = jnp.where(hits.side == 0, 1.0, 0.8)
    object_shade = jnp.where(face_in, vertical, jnp.where(which == 0, 1.1, 0.7))
    return z, jnp.where(obj, object_shade, other_shade), sid


def _colour(arrays: RenderArrays, pose, z, shade, sid, camera: CameraIntrinsics, cell_m: float):
    """rgb uint8[h, w, 3] of a frame from its depth z, face shading and surface rows ([h, w]):
    base colour x shading x distance falloff x (1 + a world-space texture) + pixel noise.

    Elementwise but for one small-table gather; kept apart from the geometry because XLA:CPU runs
    a loop that fuses a gather with its index computation as scalar code (``render_batch`` runs
    this stage vectorised over the whole batch)."""
    d_row, d_col, _ = _column_rays(pose, camera, cell_m)
    cc = _camera_constants(camera, cell_m)
    y = cc.y
    t_hit = z * cc.cells_per_z[None, :]                       # hit point in the map (cells)
    pr = pose[0] + t_hit * d_row[None, :]
    pc = pose[1] + t_hit * d_col[None, :]
    hgt = camera.height_m + y * z
    falloff = 1.0 / (1.0 + arrays.style[2] * jnp.minimum(z, camera.max_depth_m))
    tex = _hash01(jnp.floor(pr * 0.25).astype(jnp.int32), jnp.floor(pc * 0.25).astype(jnp.int32),
                  jnp.floor(hgt * 4.0).astype(jnp.int32)) - 0.5          # 20 cm x 25 cm tiles
    phase = pose[0] * 1.7 + pose[1] * 2.3 + pose[2] * 5.0      # varies the noise from view to view
    pattern = _noise_pattern(camera)
    noise = pattern[0] * jnp.cos(phase) + pattern[1] * jnp.sin(phase)
    base = arrays.surface_rgb[sid]                            # [h, w, 3]
    lum = shade * falloff * (1.0 + arrays.style[0] * tex)
    rgb = base * lum[..., None] + arrays.style[1] * noise[..., None]
    return jnp.round(jnp.clip(rgb, 0.0, 1.0) * 255.0).astype(jnp.uint8)


def _frame_depth(arrays: RenderArrays, tables: _CellTables, pose, camera: CameraIntrinsics, cell_m: float):
    """``_frame_hits`` without the surfaces: the same z (the same ops, bit for bit), zero shading and
    surface rows; XLA drops the surface and floor-material gathers (DECISIONS 8.11)."""
    halves = _frame_hits(arrays, tables, pose, camera, cell_m)
    return tuple((z, jnp.zeros_like(shade), jnp.zeros_like(sid)) for z, shade, sid in halves)


def _when_any(views, colour: Callable, shape) -> chex.Array:
    """``colour()`` (uint8[*shape, 3]), or zeros without computing it when no frame wants its view."""
    if views is None:
        return colour()
    return jax.lax.cond(jnp.any(views), colour, lambda: jnp.zeros(shape + (3,), jnp.uint8))


@functools.partial(jax.jit, static_argnames=("camera", "cell_m"))
def render_batch(arrays: RenderArrays, poses: chex.Array, camera: CameraIntrinsics = CameraIntrinsics(),
                 cell_m: float = 0.05, views: chex.Array | None = None, skip: chex.Array | None = None):
    """``render_rgbd`` over poses float32[B, ..., 3]. The geometry runs one frame at a time
    (``lax.map``): each frame's traversal loop stops on its own (under vmap the loop would run for
    the slowest frame, and its buffer updates at per-frame offsets would become scatters), and its
    buffers stay in cache; the colour stage then runs vectorised over all frames.
    ``arrays`` is one scene shared by all poses, or batched with the same leading axis B.
    ``views`` bool[B, ...] (optional): the frames whose colour and surfaces are wanted; the others
    get depth only (their rgb and surface are zeros; depth bit for bit the same), a ``cond`` per
    frame, so a navigation step that keeps no view skips the surface lookups for real.
    ``skip`` bool[B, ...] (optional): frames not rendered at all (depth, rgb and surface zeros; the
    environment's agents that hold still), the same per-frame branch.
    Returns rgb [B, ..., h, w, 3], depth [B, ..., h, w], surface [B, ..., h, w]."""
    lead = poses.shape[:-1]
    want = None if views is None else jnp.broadcast_to(jnp.asarray(views, bool), lead)
    if skip is not None:
        skip = jnp.broadcast_to(jnp.asarray(skip, bool), lead)
        want = ~skip if want is None else want & ~skip

    def hits(a, tables, ps, vs):
        full = lambda p: _frame_hits(a, tables, p, camera, cell_m)  # noqa: E731
        if vs is None:
            return jax.lax.map(full, ps)
        depth_only = lambda p: _frame_depth(a, tables, p, camera, cell_m)  # noqa: E731
        nothing = lambda p: jax.tree.map(lambda o: jnp.zeros(o.shape, o.dtype), jax.eval_shape(full, p))  # noqa: E731
        return jax.lax.map(lambda pv: jax.lax.switch(pv[1], (nothing, depth_only, full), pv[0]), (ps, vs))

    # the per-frame branch (``hits``): None, every frame whole; else 0 skip, 1 depth only, 2 whole
    which = None if want is None else jnp.where(want, 2, 1)
    if skip is not None:
        which = jnp.where(skip, 0, which)
    colour = lambda a, p, z, shade, sid: _colour(a, p, z, shade, sid, camera, cell_m)  # noqa: E731
    if arrays.top_m.ndim == 2:
        flat = poses.reshape(-1, 3)
        vs = None if which is None else which.reshape(-1)
        z, shade, sid = _stack_halves(*hits(arrays, _cell_tables(arrays), flat, vs), axis=1)   # cell tables once
        rgb = _when_any(want, lambda: jax.vmap(functools.partial(colour, arrays))(flat, z, shade, sid), z.shape)
    else:
        n_scenes = arrays.top_m.shape[0]
        grouped = poses.reshape(n_scenes, -1, 3)   # [scenes, poses per scene, 3]
        vs = None if which is None else which.reshape(grouped.shape[:2])   # None: no leaves to map over
        # int32 cell indices into the whole batch: its grids stay in place, only the small tables are
        # mapped; else each scene's grids are cut out of the batch for its frames
        indexed = arrays.top_m.size < _INDEX_LIMIT
        mapped = arrays._replace(top_m=None, bottom_m=None, surface=None, floor_surface=None) if indexed else arrays

        def per_scene(item):
            a, scene, ps, v = item
            return hits(a, _cell_tables(arrays, scene) if indexed else _cell_tables(a), ps, v)
        z, shade, sid = _stack_halves(*jax.lax.map(per_scene, (mapped, jnp.arange(n_scenes), grouped, vs)), axis=2)
        rgb = _when_any(want, lambda: jax.vmap(lambda a, *frames: jax.vmap(functools.partial(colour, a))(*frames))(
            arrays, grouped, z, shade, sid), z.shape)
    rgb, depth, sid = (o.reshape(lead + o.shape[(1 if arrays.top_m.ndim == 2 else 2):])
                       for o in (rgb, _depth(z, camera), sid))
    if want is not None:   # the colour of a depth-only frame is that of "nothing": zeros instead
        rgb = jnp.where(want[..., None, None, None], rgb, jnp.uint8(0))
    return rgb, depth, sid
