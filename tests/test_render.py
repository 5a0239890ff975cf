"""Renderer kernel: parity with the naive NumPy ray marcher, doorways, low furniture, surface ids."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.kernels.render import CEILING_SURFACE, RenderArrays, render_batch, render_rgbd
from roomseg_jax.reference.render import render_depth_surface
from roomseg_jax.sim.generator import generate
from roomseg_jax.sim.scene import CELL_M, SurfaceKind, passable

CAM = CameraIntrinsics(width=32, height=32)


def _reference(arrays: RenderArrays, pose, camera=CAM):
    a = jax.tree.map(np.asarray, arrays)
    return render_depth_surface(a.top_m, a.bottom_m, a.surface, a.floor_surface, a.band_m, a.band_surface,
                                float(a.ceiling_m), pose, camera, dz=0.002)


@pytest.fixture(scope="module")
def scenes():
    return [generate(3, "apartment", 0.6), generate(4, "office", 0.4)]


def render_fn(arrays, pose):
    return render_rgbd(arrays, pose, CAM)


def _arrays(scene):
    return jax.tree.map(jnp.asarray, scene.render_arrays())


def _door_view(scene, d: int, back_cells: float = 30.0):
    """A pose ``back_cells`` in front of door d, looking at its centre."""
    r0, c0, r1, c1 = np.asarray(scene.doors[d])
    mid = np.array([(r0 + r1) / 2, (c0 + c1) / 2])
    normal = np.array([-(c1 - c0), r1 - r0]) / np.hypot(r1 - r0, c1 - c0)
    free = np.asarray(passable(scene))
    for sign in (1.0, -1.0):
        p = mid + sign * back_cells * normal
        if free[int(p[0]), int(p[1])]:
            look = mid - p
            return np.array([p[0], p[1], np.arctan2(look[0], look[1])], np.float32)
    raise AssertionError("no free cell in front of the door")


def test_depth_matches_reference_on_random_poses(scenes, rng):
    for scene in scenes:
        arrays = _arrays(scene)
        free = np.argwhere(np.asarray(passable(scene)))
        for _ in range(3):
            r, c = free[rng.integers(len(free))] + rng.random(2)
            pose = np.array([r, c, rng.uniform(-np.pi, np.pi)], np.float32)
            _, depth, surface = render_fn(arrays, jnp.asarray(pose))
            ref_depth, ref_surface = _reference(arrays, pose)
            err = np.abs(np.asarray(depth) - ref_depth)
            assert np.isfinite(depth).all()
            assert (err <= CELL_M).mean() >= 0.995, f"pose {pose}: max err {err.max():.3f} m"
            assert (np.asarray(surface) == ref_surface).mean() >= 0.98


def test_view_through_doorway_sees_lintel_floor_and_beyond(scenes):
    scene = scenes[0]
    arrays = _arrays(scene)
    open_doors = np.flatnonzero(np.asarray(scene.door_open))
    assert open_doors.size
    d = int(open_doors[0])
    pose = _door_view(scene, d)
    _, depth, surface = (np.asarray(v) for v in render_fn(arrays, jnp.asarray(pose)))
    ref_depth, ref_surface = _reference(arrays, pose)
    assert (np.abs(depth - ref_depth) <= CELL_M).mean() >= 0.995
    door_of = np.asarray(scene.surface_door)[surface]
    centre = CAM.width // 2
    col = door_of[:, centre - 1:centre + 1]
    # straight ahead: the lintel (this door's frame) above, beyond the opening at the horizon
    assert (col[: CAM.height // 2] == d).any(), "lintel of the door not seen above the opening"
    wall_distance = 30 * CELL_M
    assert depth[CAM.height // 2, centre] > wall_distance + 0.2, "the opening does not show what is beyond"
    assert (np.asarray(scene.surface_kind)[surface[-1]] == SurfaceKind.FLOOR).all(), "floor below"


def test_surface_of_door_pixels_names_the_door_in_view(scenes):
    scene = scenes[1]
    arrays = _arrays(scene)
    doors = np.asarray(scene.doors)
    seen = 0
    for d in range(min(len(doors), 6)):
        pose = _door_view(scene, d)
        _, depth, surface = (np.asarray(v) for v in render_fn(arrays, jnp.asarray(pose)))
        door_of = np.asarray(scene.surface_door)[surface]
        rows, cols = np.nonzero(door_of >= 0)
        if rows.size == 0:
            continue
        seen += 1
        # back-project the door pixels to the map and compare with the named door's segment
        x, z = CAM.column_tangents()[cols], depth[rows, cols]
        a = pose[2]
        pr = pose[0] + z * (np.sin(a) + x * np.cos(a)) / CELL_M
        pc = pose[1] + z * (np.cos(a) - x * np.sin(a)) / CELL_M
        for k in np.unique(door_of[rows, cols]):
            sel = door_of[rows, cols] == k
            r0, c0, r1, c1 = doors[k]
            p = np.stack([pr[sel], pc[sel]], 1)
            a0, ab = np.array([r0, c0]), np.array([r1 - r0, c1 - c0])
            t = np.clip(((p - a0) @ ab) / (ab @ ab), 0, 1)
            dist = np.linalg.norm(p - (a0 + t[:, None] * ab), axis=1)
            assert dist.max() <= 4.0, f"pixels named door {k} lie {dist.max():.1f} cells from it"
    assert seen >= 2


def _box_room(furniture_top: float) -> RenderArrays:
    """A 60x60-cell room (walls 2 cells), one low box of height ``furniture_top`` at cols 30..34."""
    H = W = 60
    top = np.zeros((H, W), np.float32)
    top[:2], top[-2:], top[:, :2], top[:, -2:] = 2.6, 2.6, 2.6, 2.6
    top[20:40, 30:35] = furniture_top
    surface = np.where(top > 0, 2, 0).astype(np.int32)
    surface[20:40, 30:35] = 3
    return RenderArrays(top_m=jnp.asarray(top), bottom_m=jnp.zeros((H, W)), surface=jnp.asarray(surface),
                        floor_surface=jnp.full((H, W), 4, jnp.int32),
                        surface_rgb=jnp.asarray(np.random.default_rng(0).random((5, 3)), jnp.float32),
                        band_m=jnp.tile(jnp.array([-1e3, 1e3]), (5, 1)), band_surface=jnp.zeros(5, jnp.int32),
                        ceiling_m=jnp.float32(2.6), style=jnp.array([0.1, 0.02, 0.05]))


def test_sees_over_low_furniture_to_the_wall():
    arrays = _box_room(0.5)
    pose = jnp.array([30.0, 10.0, 0.0])                        # looking along +col at the box
    _, depth, surface = (np.asarray(v) for v in render_fn(arrays, pose))
    centre = CAM.width // 2
    # horizon row: over the 0.5 m box to the wall face at col 58 (exact planar depth)
    assert depth[CAM.height // 2 - 1, centre] == pytest.approx((58 - 10) * CELL_M, abs=1e-3)
    assert surface[CAM.height // 2 - 1, centre] == 2
    # a row that looks down onto the box front / top sees it, not the wall
    assert (surface[:, centre] == 3).any()
    ref_depth, ref_surface = _reference(arrays, np.asarray(pose))
    assert (np.abs(depth - ref_depth) <= CELL_M).mean() >= 0.995
    assert (surface == ref_surface).mean() >= 0.98


def test_rgb_finite_and_varied(scenes):
    rgbs = []
    for scene in scenes:
        arrays = _arrays(scene)
        r, c = np.unravel_index(np.argmax(ndimage.distance_transform_edt(np.asarray(passable(scene)))), scene.shape)
        rgb, depth, surface = render_rgbd(arrays, jnp.array([r + 0.5, c + 0.5, 0.3]), CameraIntrinsics(64, 64))
        rgb = np.asarray(rgb)
        assert rgb.dtype == np.uint8 and rgb.shape == (64, 64, 3)
        assert rgb.std() > 10 and len(np.unique(rgb.reshape(-1, 3), axis=0)) > 200
        assert (np.asarray(surface) == CEILING_SURFACE).any(), "the ceiling is rendered"
        rgbs.append(rgb)
    assert np.abs(rgbs[0].astype(int) - rgbs[1].astype(int)).mean() > 10


def test_vmap_and_render_batch_equal_loop(scenes):
    arrays = _arrays(scenes[0])
    free = np.argwhere(np.asarray(passable(scenes[0])))
    poses = jnp.asarray(np.concatenate([free[::len(free) // 4][:4] + 0.5, np.linspace(0, 3, 4)[:, None]], 1), jnp.float32)
    loop = [render_fn(arrays, p) for p in poses]
    vm = jax.vmap(lambda p: render_rgbd(arrays, p, CAM))(poses)
    bt = render_batch(arrays, poses, CAM)
    for i, item in enumerate(loop):
        for k in range(3):
            np.testing.assert_array_equal(np.asarray(vm[k][i]), np.asarray(item[k]))
            np.testing.assert_array_equal(np.asarray(bt[k][i]), np.asarray(item[k]))


def test_compiles_once(scenes):
    fn = jax.jit(chex.assert_max_traces(lambda a, p: render_rgbd(a, p, CAM), n=1))
    arrays = _arrays(scenes[0])
    free = np.argwhere(np.asarray(passable(scenes[0])))
    for i in range(3):
        r, c = free[i * 97 % len(free)]
        fn(arrays, jnp.array([r + 0.5, c + 0.5, 0.7 * i], jnp.float32))


def test_render_batch_over_scenes_and_views(scenes):
    from roomseg_jax.sim.scene import stack_scenes, unstack_scene
    batch = stack_scenes(scenes)
    poses = []
    for s in scenes:
        r, c = np.unravel_index(np.argmax(ndimage.distance_transform_edt(np.asarray(passable(s)))), s.shape)
        poses.append([[r + 0.5, c + 0.5, v * np.pi / 6] for v in range(3)])
    poses = jnp.asarray(poses, jnp.float32)                              # [2 scenes, 3 views, 3]
    rgb, depth, surface = render_batch(batch.render_arrays(), poses, CAM)
    assert rgb.shape == (2, 3, 32, 32, 3) and depth.shape == (2, 3, 32, 32)
    # vmap over scenes and views (render_rgbd's vmap rule) gives the same frames
    nested = jax.vmap(jax.vmap(lambda a, p: render_rgbd(a, p, CAM), in_axes=(None, 0)))(batch.render_arrays(), poses)
    for k, item in enumerate((rgb, depth, surface)):
        np.testing.assert_array_equal(np.asarray(nested[k]), np.asarray(item))
    for i in range(2):
        item = jax.tree.map(jnp.asarray, unstack_scene(batch, i).render_arrays())
        for v in range(3):
            one = render_rgbd(item, poses[i, v], CAM)
            np.testing.assert_array_equal(np.asarray(depth[i, v]), np.asarray(one[1]))
            np.testing.assert_array_equal(np.asarray(surface[i, v]), np.asarray(one[2]))


def test_render_batch_cuts_each_scene_out_when_int32_cannot_index_the_batch(scenes, monkeypatch):
    """A batch of scenes too big for int32 cell indices (``_INDEX_LIMIT``; here lowered to one cell)
    renders each scene from its own grids: the same frames as the batch-indexed path."""
    from roomseg_jax.kernels import render
    from roomseg_jax.sim.scene import stack_scenes
    batch = stack_scenes(scenes).render_arrays()
    poses = []
    for s in scenes:
        r, c = np.unravel_index(np.argmax(ndimage.distance_transform_edt(np.asarray(passable(s)))), s.shape)
        poses.append([[r + 0.5, c + 0.5, v * np.pi / 4] for v in range(2)])
    poses = jnp.asarray(poses, jnp.float32)
    indexed = render_batch(batch, poses, CAM)
    monkeypatch.setattr(render, "_INDEX_LIMIT", 1)
    cut = render_batch(batch, poses, CAM)
    for a, b in zip(indexed, cut):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_render_command_writes_a_panel(tmp_path, capsys):
    import argparse

    from roomseg_jax.commands import render as command
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    out = tmp_path / "panel.png"
    args = parser.parse_args(["--scene", "procedural:apartment:seed=3:clutter=0.2", "--out", str(out), "--size", "32"])
    assert command.main(args) == 0
    assert out.stat().st_size > 10_000
    bad = parser.parse_args(["--scene", "procedural:castle", "--out", str(out)])
    assert command.main(bad) == 2 and "kind must be one of" in capsys.readouterr().err


def _random_poses(scenes, rng, n: int = 4):
    """float32[scenes, n, 3]: fresh random poses on each scene's passable cells, any heading."""
    poses = []
    for s in scenes:
        free = np.argwhere(np.asarray(passable(s)))
        pick = free[rng.choice(len(free), n)] + rng.random((n, 2))
        poses.append(np.concatenate([pick, rng.uniform(-np.pi, np.pi, (n, 1))], 1))
    return jnp.asarray(poses, jnp.float32)


def test_depth_only_frames_keep_their_depth_bit_for_bit(scenes, rng):
    """``views``: the frames asked for are the full render; the others have the same depth, bit for
    bit, and zero rgb / surface (one scene shared, and a batch of scenes, fresh random poses)."""
    from roomseg_jax.sim.scene import stack_scenes
    batch = stack_scenes(scenes)
    poses = _random_poses(scenes, rng)                              # [2 scenes, 4 poses, 3]
    views = jnp.asarray(rng.random((2, 4)) < 0.5).at[0, 0].set(True).at[0, 1].set(False)
    for arrays, p, v in ((batch.render_arrays(), poses, views), (_arrays(scenes[0]), poses[0], views[0])):
        full = render_batch(arrays, p, CAM)
        part = render_batch(arrays, p, CAM, views=v)
        np.testing.assert_array_equal(np.asarray(part[1]), np.asarray(full[1]))
        keep = np.asarray(v)
        for k in (0, 2):
            np.testing.assert_array_equal(np.asarray(part[k])[keep], np.asarray(full[k])[keep])
            assert not np.asarray(part[k])[~keep].any()


def test_skipped_frames_are_zeros_and_the_others_unchanged(scenes, rng):
    """``skip``: the frames not skipped are bit for bit those of a render without it (with and without
    ``views``), the skipped ones zeros in rgb, depth and surface (one scene shared, and a batch of
    scenes, fresh random poses)."""
    from roomseg_jax.sim.scene import stack_scenes
    batch = stack_scenes(scenes)
    poses = _random_poses(scenes, rng)                              # [2 scenes, 4 poses, 3]
    views = jnp.asarray(rng.random((2, 4)) < 0.5).at[0, 0].set(True).at[1, 0].set(False)
    skip = jnp.asarray(rng.random((2, 4)) < 0.5).at[0, 0].set(True).at[0, 1].set(False).at[1, 0].set(False)
    for arrays, p, v, s in ((batch.render_arrays(), poses, views, skip),
                            (_arrays(scenes[0]), poses[0], views[0], skip[0])):
        for vs in (None, v):
            want = render_batch(arrays, p, CAM, views=vs)
            got = render_batch(arrays, p, CAM, views=vs, skip=s)
            keep = ~np.asarray(s)
            for k in range(3):
                np.testing.assert_array_equal(np.asarray(got[k])[keep], np.asarray(want[k])[keep])
                assert not np.asarray(got[k])[~keep].any()
