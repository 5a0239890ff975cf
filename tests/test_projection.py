"""Depth projection: parity with the NumPy reference, geometry on analytic scenes, vmap, compile once, bad input."""

from __future__ import annotations

import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.kernels import projection as P
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.reference import projection as R

CAM = CameraIntrinsics(width=32, height=32)
H = W = 96


def wall_depth(cam: CameraIntrinsics, wall_m: float) -> np.ndarray:
    """Planar depth of a floor plus a wall facing the camera ``wall_m`` metres ahead (no ceiling)."""
    y = cam.row_tangents()[:, None] * np.ones((1, cam.width), np.float32)
    with np.errstate(divide="ignore"):
        floor = np.where(y < 0, cam.height_m / -y, np.inf)
    return np.minimum(floor, wall_m).astype(np.float32)


def random_depth(rng, cam=CAM) -> np.ndarray:
    d = rng.uniform(0.2, 4.5, (cam.height, cam.width)).astype(np.float32)
    d[rng.random(d.shape) < 0.05] = 0.0
    d[rng.random(d.shape) < 0.03] = np.nan
    d[rng.random(d.shape) < 0.03] = -1.0
    return d


def random_pose(rng) -> np.ndarray:
    return np.array([rng.uniform(20, H - 20), rng.uniform(20, W - 20), rng.uniform(-np.pi, np.pi)], np.float32)


@pytest.fixture(scope="module")
def project():
    return jax.jit(functools.partial(P.project_depth, camera=CAM, stride=1))


def _empty():
    return P.init_agent_map(H, W)


def test_wall_ahead_is_obstacle_and_floor_before_it_is_free(project):
    pose = jnp.array([48.5, 20.5, 0.0])                 # facing +col
    amap = project(_empty(), jnp.asarray(wall_depth(CAM, 2.0)), pose)
    obst = np.asarray(P.obstacle_map(amap))
    free = np.asarray(P.free_map(amap))
    rows = np.flatnonzero(obst[:, 60])                  # 2 m = 40 cells ahead, 90 deg fov: rows 8.5..88.5
    assert rows.min() >= 8 and rows.max() <= 88 and len(rows) >= 30   # 32 columns over 80 cells
    assert not obst[:, :60].any() and not obst[:, 61:].any()
    assert free[48, 20:60].all()                         # own cell up to the wall, carved
    assert not free[48, 61:].any()                       # nothing behind the wall
    assert not free[:, :20].any()                        # nothing behind the camera


def test_heading_rotates_the_projection(project):
    pose = jnp.array([20.5, 48.5, np.pi / 2])           # facing +row
    amap = project(_empty(), jnp.asarray(wall_depth(CAM, 2.0)), pose)
    obst = np.asarray(P.obstacle_map(amap))
    assert obst[60].sum() >= 30 and not obst[:60].any() and not obst[61:].any()
    assert np.asarray(amap.seen_free)[21:60, 48].all()


def test_beyond_range_is_no_obstacle_but_carves_to_range(project):
    pose = jnp.array([48.5, 10.5, 0.0])
    amap = project(_empty(), jnp.asarray(wall_depth(CAM, 5.0)), pose)
    assert not np.asarray(P.obstacle_map(amap)).any()
    free = np.asarray(amap.seen_free)
    assert free[48, 10:68].all() and not free[48, 72:].any()   # 3 m = 60 cells


def test_invalid_depth_is_ignored_never_on_the_robot_cell(project):
    pose = jnp.array([48.5, 48.5, 0.3])
    for bad in (0.0, -2.0, np.nan, np.inf):
        amap = project(_empty(), jnp.full((CAM.height, CAM.width), bad, jnp.float32), pose)
        assert float(jnp.sum(amap.hits)) == 0.0
        free = np.asarray(amap.seen_free)
        assert free.sum() == 1 and free[48, 48]          # only the robot's own cell
        assert not np.isnan(np.asarray(amap.hits)).any()


def test_pixel_mask_drops_pixels(project):
    pose = jnp.array([48.5, 20.5, 0.0])
    mask = np.zeros((CAM.height, CAM.width), bool)
    mask[:, :16] = True                                  # left half of the image only
    amap = project(_empty(), jnp.asarray(wall_depth(CAM, 2.0)), pose, pixel_mask=jnp.asarray(mask))
    obst = np.asarray(P.obstacle_map(amap))
    # left of the heading = toward -row (heading 0 looks along +col, right is +row)
    assert obst[:48, 60].any() and not obst[49:, 60].any()


def test_points_accumulate_over_frames(project):
    pose = jnp.array([48.5, 20.5, 0.0])
    d = jnp.asarray(wall_depth(CAM, 2.0))
    a1 = project(_empty(), d, pose)
    a2 = project(a1, d, pose)
    np.testing.assert_array_equal(np.asarray(a2.hits), 2 * np.asarray(a1.hits))
    np.testing.assert_array_equal(np.asarray(a2.seen_free), np.asarray(a1.seen_free))
    assert float(jnp.sum(a1.hits)) == CAM.width * CAM.height       # every pixel within range


def _within_one_cell(a: np.ndarray, b: np.ndarray) -> bool:
    """Every cell where a and b differ has, within one cell, a cell where the other one agrees."""
    grow = functools.partial(ndimage.maximum_filter, size=3)
    return bool(np.all(a <= grow(b)) and np.all(b <= grow(a)))


@pytest.mark.parametrize("stride,tall", [(1, None), (2, None), (2, (2.0, 2.6))])
def test_parity_with_numpy_reference(rng, stride, tall):
    fn = jax.jit(functools.partial(P.project_depth, camera=CAM, stride=stride, tall_band_m=tall))
    hits, seen = np.zeros((H, W, 3), np.float32), np.zeros((H, W), bool)
    amap = _empty()
    for _ in range(6):
        depth, pose = random_depth(rng), random_pose(rng)
        hits, seen = R.project_depth(hits, seen, depth, pose, CAM, stride=stride, tall_band_m=tall)
        amap = fn(amap, jnp.asarray(depth), jnp.asarray(pose))
    got_hits, got_seen = np.asarray(amap.hits), np.asarray(amap.seen_free)
    assert got_hits.sum() == hits.sum() > 0
    assert np.abs(got_hits - hits).sum() <= 0.01 * hits.sum()
    for b in range(3):
        assert _within_one_cell(got_hits[..., b], hits[..., b])
    assert (got_seen != seen).sum() <= 0.01 * seen.sum()
    assert _within_one_cell(got_seen, seen)


def test_tall_band_keeps_only_the_top_points_of_that_height(project):
    """A wall 2 m ahead seen by a camera at 1.25 m (90 degrees): its points reach 3.25 m. With a
    tall band of 2.35-2.45 m the top band holds the points of that slice only, at the wall; the
    other bands are unchanged."""
    pose = jnp.array([48.5, 20.5, 0.0])
    d = jnp.asarray(wall_depth(CAM, 2.0))
    every = project(_empty(), d, pose)
    tall = jax.jit(functools.partial(P.project_depth, camera=CAM, stride=1, tall_band_m=(2.35, 2.45)))(_empty(), d, pose)
    np.testing.assert_array_equal(np.asarray(tall.hits[..., :2]), np.asarray(every.hits[..., :2]))
    top, all_top = np.asarray(tall.hits[..., 2]), np.asarray(every.hits[..., 2])
    assert 0 < top.sum() < 0.2 * all_top.sum() and (top <= all_top).all()
    assert not top[:, :60].any() and top[:, 60].sum() == top.sum()
    with pytest.raises(ValueError, match="tall_band_m"):
        P.project_depth(_empty(), d, pose, CAM, tall_band_m=(1.0, 2.0))


def test_masked_depth_parity_and_masked_out_is_invalid(rng):
    depth, pose = random_depth(rng), random_pose(rng)
    mask = rng.random(depth.shape) < 0.3
    fn = jax.jit(functools.partial(P.project_masked_depth, camera=CAM, map_shape=(H, W)))
    got = np.asarray(fn(jnp.asarray(mask), jnp.asarray(depth), jnp.asarray(pose)))
    ref = R.project_masked_depth(mask, depth, pose, CAM, (H, W))
    assert got.sum() == ref.sum() > 0 and _within_one_cell(got, ref)
    n_valid = (mask & np.isfinite(depth) & (depth > 0) & (depth <= 3.0)).sum()
    assert got.sum() <= n_valid
    empty = fn(jnp.zeros_like(jnp.asarray(mask)), jnp.asarray(depth), jnp.asarray(pose))
    assert float(empty.sum()) == 0.0                      # nothing on the robot's cell


def test_vmap_equals_loop_and_compiles_once(rng):
    B = 3
    depth = np.stack([random_depth(rng) for _ in range(B)])
    pose = np.stack([random_pose(rng) for _ in range(B)])
    maps = jax.tree.map(lambda x: jnp.stack([x] * B), _empty())
    def one_frame(amap, depth, pose):
        return P.project_depth(amap, depth, pose, CAM)

    fn = jax.jit(chex.assert_max_traces(one_frame, n=1))
    batched = jax.jit(jax.vmap(functools.partial(P.project_depth, camera=CAM)))(maps, jnp.asarray(depth), jnp.asarray(pose))
    for b in range(B):
        one = fn(_empty(), jnp.asarray(depth[b]), jnp.asarray(pose[b]))
        np.testing.assert_array_equal(np.asarray(one.hits), np.asarray(batched.hits[b]))
        np.testing.assert_array_equal(np.asarray(one.seen_free), np.asarray(batched.seen_free[b]))


def test_bad_input_raises_clear_errors():
    amap, d, pose = _empty(), jnp.ones((CAM.height, CAM.width)), jnp.zeros(3)
    with pytest.raises(ValueError, match="depth_m must have shape"):
        P.project_depth(amap, jnp.ones((CAM.height, CAM.width + 1)), pose, CAM)
    with pytest.raises(TypeError, match="depth_m must be floating"):
        P.project_depth(amap, jnp.ones((CAM.height, CAM.width), jnp.int32), pose, CAM)
    with pytest.raises(ValueError, match="pose must be"):
        P.project_depth(amap, d, jnp.zeros(2), CAM)
    with pytest.raises(TypeError, match="mask must be bool"):
        P.project_depth(amap, d, pose, CAM, pixel_mask=jnp.ones((CAM.height, CAM.width)))
    with pytest.raises(ValueError, match="stride"):
        P.project_depth(amap, d, pose, CAM, stride=0)
    with pytest.raises(ValueError, match="amap must hold"):
        P.project_depth(P.init_agent_map(4, 4).replace(seen_free=jnp.zeros((5, 4), bool)), d, pose, CAM)
    with pytest.raises(ValueError, match="map_shape"):
        P.project_masked_depth(jnp.ones((CAM.height, CAM.width), bool), d, pose, CAM, (0, 5))
    with pytest.raises(ValueError, match="NaN"):
        P.check_depth_values(np.array([[1.0, np.nan]]))
    with pytest.raises(ValueError, match="negative"):
        P.check_depth_values(np.array([[1.0, -1.0]]))
    P.check_depth_values(np.array([[0.0, 2.0]]))


def test_map_edges_drop_points_off_the_map():
    small = P.init_agent_map(16, 16)
    pose = jnp.array([8.5, 8.5, 0.0])
    amap = jax.jit(functools.partial(P.project_depth, camera=CAM, stride=1))(small, jnp.asarray(wall_depth(CAM, 2.0)), pose)
    assert float(amap.hits[..., 1].sum()) == 0.0          # the wall is 40 cells away: off a 16-cell map
    assert np.asarray(amap.seen_free)[8, 8:].all()        # carving clipped to the map, no error


@pytest.mark.slow
def test_scan_of_a_rendered_scene_matches_its_geometry():
    """Renderer -> projection: obstacle points sit on occupied cells, carved cells are free."""
    from roomseg_jax.kernels.render import render_batch
    from roomseg_jax.sim.generator import generate
    from roomseg_jax.sim.scene import passable

    cam = CameraIntrinsics(width=64, height=64)
    scene = generate(3)
    H, W = scene.shape
    inner = np.argwhere(ndimage.binary_erosion(np.asarray(passable(scene)), iterations=8))
    r, c = inner[len(inner) // 2]
    poses = np.array([[r + 0.5, c + 0.5, k * np.pi / 6] for k in range(12)], np.float32)   # a 360-degree scan
    _, depth, _ = render_batch(scene.render_arrays(), jnp.asarray(poses), cam)
    step = jax.jit(functools.partial(P.project_depth, camera=cam, stride=1))
    amap = P.init_agent_map(H, W)
    for k in range(12):
        amap = step(amap, depth[k], jnp.asarray(poses[k]))
    top, bottom = np.asarray(scene.top_m), np.asarray(scene.bottom_m)
    occupied = (top > 0.25) & (bottom < 1.5)                  # something in the obstacle band
    obst, free = np.asarray(P.obstacle_map(amap)), np.asarray(P.free_map(amap))
    assert obst.sum() > 100 and not (obst & ~ndimage.binary_dilation(occupied)).any()
    wrong = free & occupied                                  # only where a sparse pixel grid missed a wall cell
    assert free.sum() > 1000 and wrong.sum() <= 0.002 * free.sum()
    assert not (wrong & ~ndimage.binary_dilation(obst)).any()
    assert np.asarray(amap.seen_free)[r, c]


def test_benchmark_quick_runs():
    from roomseg_jax.benchmarks import projection as bench
    rows = bench.run(quick=True)
    assert rows and all(r.ours_ms > 0 and r.ref_ms > 0 for r in rows)


def test_window_holds_every_cell_a_frame_changes(rng):
    """Points and carving on ``map_window`` equal both on the whole map (no window), bit for bit,
    at every heading, near the map's edges too, with a wide-angle camera and full-range depth."""
    for cam, rng_m in ((CAM, 2.0), (CameraIntrinsics(width=24, height=16, hfov_deg=120.0), 1.0)):
        assert P.window_size(cam, rng_m, 0.05) < H                  # a real window, not the whole map
        whole = jax.jit(lambda m, g, p, cam=cam, rng_m=rng_m: P.project_into_window(
            m, (0, 0), (H, W), g, p, cam, sensor_range_m=rng_m, cell_m=0.05, stride=1))

        @jax.jit
        def windowed(m, g, p, cam=cam, rng_m=rng_m):
            origin, size = P.map_window(p, (H, W), cam, rng_m, 0.05)
            win = P.project_into_window(P.slice_window(m, origin, size), origin, (H, W), g, p, cam,
                                        sensor_range_m=rng_m, cell_m=0.05, stride=1)
            return P.update_window(m, win, origin)

        for k in range(8):
            heading = k * np.pi / 4 + rng.uniform(-0.1, 0.1)
            pose = np.array([rng.uniform(5, H - 5), rng.uniform(5, W - 5), heading], np.float32)
            depth = rng.uniform(0.8, 1.0, (cam.height, cam.width)).astype(np.float32) * rng_m   # reaches the range
            g = P.frame_geometry(jnp.asarray(depth), jnp.asarray(pose), cam, 0.05)
            a, b = whole(_empty(), g, jnp.asarray(pose)), windowed(_empty(), g, jnp.asarray(pose))
            assert int(a.seen_free.sum()) > 0 and float(a.hits.sum()) > 0
            np.testing.assert_array_equal(np.asarray(a.seen_free), np.asarray(b.seen_free))
            np.testing.assert_array_equal(np.asarray(a.hits), np.asarray(b.hits))


def test_project_into_windows_equals_the_per_window_loop(rng):
    """The batched, staged ``project_into_windows`` gives each window what ``project_into_window`` does."""
    B, mask = 3, np.arange(CAM.height)[:, None] < 20 * np.ones((1, CAM.width), bool)
    poses = np.stack([random_pose(rng) for _ in range(B)])
    depths = np.stack([random_depth(rng) for _ in range(B)])
    origins, size = jax.vmap(lambda p: P.map_window(p, (H, W), CAM, 3.0, 0.05)[0])(jnp.asarray(poses)), \
        P.map_window(jnp.asarray(poses[0]), (H, W), CAM, 3.0, 0.05)[1]
    base = P.init_agent_map(*size)
    windows = P.AgentMap(hits=jnp.asarray(rng.integers(0, 2, (B,) + base.hits.shape), jnp.float32),
                         seen_free=jnp.asarray(rng.random((B,) + base.seen_free.shape) < 0.3))
    geometry = jax.vmap(lambda d, p: P.frame_geometry(d, p, CAM, 0.05))(jnp.asarray(depths), jnp.asarray(poses))
    kw = dict(sensor_range_m=3.0, cell_m=0.05, stride=2, pixel_mask=jnp.asarray(mask))
    out = jax.jit(lambda w, o, g, p: P.project_into_windows(w, o, (H, W), g, p, CAM, **kw))(windows, origins, geometry,
                                                                                             jnp.asarray(poses))
    for b in range(B):
        pick = lambda t: jax.tree.map(lambda x: x[b], t)  # noqa: E731
        one = P.project_into_window(pick(windows), (origins[0][b], origins[1][b]), (H, W), pick(geometry),
                                    jnp.asarray(poses[b]), CAM, **kw)
        np.testing.assert_array_equal(np.asarray(out.hits[b]), np.asarray(one.hits))
        np.testing.assert_array_equal(np.asarray(out.seen_free[b]), np.asarray(one.seen_free))
