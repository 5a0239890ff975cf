"""Batched environment: motion and collisions, sensing into maps, coverage, done flags, scan."""

from __future__ import annotations

import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.sim import env
from roomseg_jax.sim.env import Action, EnvParams
from roomseg_jax.sim.generator import generate
from roomseg_jax.sim.scene import obstacle_2d, passable, stack_scenes

PARAMS = EnvParams(camera=CameraIntrinsics(width=32, height=32))


def _open_start(scene, heading=0.0):
    d = ndimage.distance_transform_edt(np.asarray(passable(scene)))
    r, c = np.unravel_index(d.argmax(), d.shape)
    return [r + 0.5, c + 0.5, heading]


@pytest.fixture(scope="module")
def world():
    scenes = [generate(5, "apartment", 0.5), generate(6, "apartment", 0.3)]   # different sizes: padded
    batch = stack_scenes(scenes)
    starts = np.array([_open_start(s) for s in scenes], np.float32)
    state, obs = env.reset(PARAMS, jax.random.PRNGKey(0), batch, starts)
    return scenes, batch, starts, state, obs


def test_reset_observation(world):
    scenes, batch, starts, state, obs = world
    assert obs.rgb.shape == (2, 32, 32, 3) and obs.rgb.dtype == jnp.uint8
    assert obs.depth.shape == (2, 32, 32) and bool(jnp.isfinite(obs.depth).all())
    np.testing.assert_allclose(np.asarray(obs.pose), starts)
    assert state.amap.hits.shape == (2,) + batch.top_m.shape[1:] + (3,)
    assert bool(((obs.coverage > 0) & (obs.coverage < 1)).all())
    assert (np.asarray(state.steps) == 0).all()


def test_turns_and_forward(world):
    _, batch, starts, state, _ = world
    s1, o1 = env.step(PARAMS, batch, state, jnp.array([Action.TURN_LEFT, Action.TURN_RIGHT]))
    np.testing.assert_allclose(np.asarray(s1.pose[:, 2]), starts[:, 2] + np.array([-1, 1]) * math.pi / 6, atol=1e-6)
    s2, o2 = env.step(PARAMS, batch, s1, jnp.array([Action.FORWARD, Action.FORWARD]))
    moved = np.linalg.norm(np.asarray(s2.pose[:, :2] - s1.pose[:, :2]), axis=1)
    np.testing.assert_allclose(moved, 5.0, atol=1e-4)          # 0.25 m = 5 cells
    np.testing.assert_array_equal(np.asarray(s2.steps), 2)
    np.testing.assert_allclose(np.asarray(s2.odom), np.asarray(s2.pose))   # exact odometry by default
    assert not bool(o2.collided.any())


def test_collisions_never_inside_and_blocked_stays(world):
    scenes, batch, _, state, _ = world
    fwd = jnp.array([Action.FORWARD, Action.FORWARD])
    obstacles = [np.asarray(obstacle_2d(s)) for s in scenes]
    blocked_seen = 0
    st = state
    for _ in range(14):
        prev = np.asarray(st.pose)
        st, obs = env.step(PARAMS, batch, st, fwd)
        pose = np.asarray(st.pose)
        for i, s in enumerate(scenes):
            assert not bool(env.collides(s, jnp.asarray(pose[i, :2]), PARAMS.robot_radius_m / 0.05))
            r, c = int(pose[i, 0]), int(pose[i, 1])
            assert not obstacles[i][r, c]
            if bool(obs.collided[i]):
                np.testing.assert_array_equal(pose[i], prev[i])
                blocked_seen += 1
    assert blocked_seen >= 2          # 14 x 0.25 m from the most open cell (< 1.5 m clearance) reaches a wall


def test_maps_from_depth_and_wall_map(world):
    _, batch, _, state, _ = world
    st, views = env.scan(PARAMS, batch, state)
    assert views["rgb"].shape == (2, 12, 32, 32, 3) and views["depth"].shape == (2, 12, 32, 32)
    headings = np.asarray(views["pose"][:, :, 2])
    np.testing.assert_allclose(np.diff(headings, axis=1), math.pi / 6, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(st.steps), 12)
    hits, wall_hits = np.asarray(st.amap.hits), np.asarray(st.wall_map.hits)
    assert (wall_hits <= hits).all() and wall_hits.sum() < hits.sum()
    assert (hits[..., 1] > 0).sum() > 100                       # walls / furniture seen in the obstacle band
    explored = np.asarray(st.amap.seen_free)
    obstacle = np.asarray(obstacle_2d(batch))
    assert (explored & ~obstacle).sum() > 0.9 * explored.sum()   # carved cells are really free
    # the wall map's top band holds only ceiling-high points (tall_band_m): on structure that reaches
    # the ceiling (walls, lintels), never on furniture, which stops at 2.3 m
    tall = wall_hits[..., 2] > 0
    top, ceiling = np.asarray(batch.top_m), np.asarray(batch.ceiling_m)
    reaches = ndimage.maximum_filter(top >= ceiling[:, None, None] - 0.05, size=(1, 3, 3))  # a cell's scatter
    assert tall.sum() > 50 and (tall <= reaches).all()
    st, obs = env.step(PARAMS, batch, st, jnp.array([Action.FORWARD, Action.FORWARD]))
    assert bool((obs.coverage > world[4].coverage).all())     # the scan explored more than the first view
    # the windowed running count equals a full recount
    full = (np.asarray(st.amap.seen_free) | (np.asarray(st.amap.hits).sum(-1) > 0)) & np.asarray(st.explorable)
    np.testing.assert_allclose(np.asarray(obs.coverage), full.sum((1, 2)) / np.asarray(st.explorable).sum((1, 2)),
                               rtol=1e-6)


def test_done_flags(world):
    _, batch, _, state, _ = world
    s1, o1 = env.step(PARAMS, batch, state, jnp.array([Action.STOP, Action.FORWARD]))
    np.testing.assert_array_equal(np.asarray(o1.done), [True, False])
    s2, o2 = env.step(PARAMS, batch, s1, jnp.array([Action.FORWARD, Action.TURN_LEFT]))
    np.testing.assert_array_equal(np.asarray(s2.pose[0]), np.asarray(s1.pose[0]))   # done agents stay
    np.testing.assert_array_equal(np.asarray(s2.amap.hits[0]), np.asarray(s1.amap.hits[0]))   # and map no more
    assert not np.array_equal(np.asarray(s2.amap.hits[1]), np.asarray(s1.amap.hits[1]))
    np.testing.assert_array_equal(np.asarray(s2.steps), [1, 2])
    st = s2
    for _ in range(3):   # only STOP ends an agent (step budgets are the caller's: the runner's)
        st, obs = env.step(PARAMS, batch, st, jnp.array([Action.TURN_LEFT, Action.TURN_LEFT]))
    np.testing.assert_array_equal(np.asarray(obs.done), [True, False])
    np.testing.assert_array_equal(np.asarray(st.steps), [1, 5])


def test_same_key_same_run_and_noise(world):
    scenes, batch, starts, _, _ = world
    noisy = EnvParams(camera=PARAMS.camera, motion_noise_m=0.02, turn_noise_deg=2.0, depth_noise=0.01)
    runs = []
    for _ in range(2):
        st, _ = env.reset(noisy, jax.random.PRNGKey(3), batch, starts)
        st, obs = env.step(noisy, batch, st, jnp.array([Action.FORWARD, Action.TURN_RIGHT]))
        runs.append((np.asarray(st.pose), np.asarray(obs.depth)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert not np.allclose(runs[0][0], np.asarray(st.odom))      # odometry drifts from the true pose


def test_step_compiles_once(world):
    _, batch, _, state, _ = world
    fn = jax.jit(chex.assert_max_traces(env._step, n=1), static_argnums=0)
    st = state
    for a in (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT):
        st, _ = fn(PARAMS, batch, st, jnp.full((2,), a, jnp.int32))


def test_bad_starts_and_actions(world):
    scenes, batch, starts, state, _ = world
    wall = np.argwhere(np.asarray(obstacle_2d(scenes[0])))[0]
    bad = starts.copy()
    bad[0, :2] = wall + 0.5
    with pytest.raises(ValueError, match="start 0 .* inside a wall"):
        env.reset(PARAMS, jax.random.PRNGKey(0), batch, bad)
    with pytest.raises(ValueError, match="off the"):
        env.reset(PARAMS, jax.random.PRNGKey(0), batch, starts + np.array([1e4, 0, 0], np.float32))
    with pytest.raises(ValueError, match="actions must be"):
        env.step(PARAMS, batch, state, jnp.zeros(3, jnp.int32))


def test_donated_step_equals_plain_step(world):
    _, batch, starts, state, _ = world
    actions = jnp.array([Action.FORWARD, Action.TURN_RIGHT])
    plain, obs_plain = env.step(PARAMS, batch, state, actions)
    fresh, _ = env.reset(PARAMS, jax.random.PRNGKey(0), batch, starts)
    donated, obs_donated = env.step(PARAMS, batch, fresh, actions, donate=True)
    for a, b in zip(jax.tree.leaves((plain, obs_plain)), jax.tree.leaves((donated, obs_donated))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_noise_depends_on_the_episode_not_its_slot_or_its_waits(world):
    """Batch invariance (issue 18): with per-episode keys (``agent_keys``), agent 1's noisy poses and
    map are the same whether it runs beside agent 0, alone, or at slot 0, and whatever it waited (a
    STOP through the adapter senses nothing and draws no noise)."""
    from roomseg_jax.sim.adapter import SimEnv
    scenes, batch, starts, _, _ = world
    noisy = EnvParams(camera=PARAMS.camera, motion_noise_m=0.02, turn_noise_deg=2.0, depth_noise=0.01)
    sim = SimEnv(noisy, views=False)
    key = jax.random.PRNGKey(7)
    plan = [Action.FORWARD, Action.TURN_RIGHT, Action.FORWARD, Action.FORWARD]

    def run(idx, ids, waits):
        """Agent 1's (true pose, hits) after ``plan`` in a batch of scenes ``idx``, episode ids ``ids``;
        it holds still (STOP) for ``waits`` steps before its second action."""
        sc = stack_scenes([scenes[i] for i in idx])
        st = sim.reset(env.agent_keys(key, ids), sc, starts[list(idx)])
        me = list(idx).index(1)
        acts = plan[:1] + [Action.STOP] * waits + plan[1:]
        for a in acts:
            st, _ = sim.step(sc, st, jnp.full((len(idx),), Action.FORWARD, jnp.int32).at[me].set(int(a)))
        h, w = scenes[1].shape
        return np.asarray(st.pose[me]), np.asarray(st.amap.hits[me, :h, :w])

    pose_pair, hits_pair = run((0, 1), (0, 1), 0)
    pose_alone, hits_alone = run((1,), (1,), 0)
    pose_waited, hits_waited = run((1, 0), (1, 0), 3)
    for pose, hits in ((pose_alone, hits_alone), (pose_waited, hits_waited)):
        np.testing.assert_array_equal(pose, pose_pair)
        np.testing.assert_array_equal(hits, hits_pair)
    other, _ = run((1,), (5,), 0)          # another episode id: other noise
    assert not np.array_equal(other, pose_pair)


def test_a_blocked_forward_slides_along_the_wall_with_env_slide():
    """``env.slide``: a move at 30 degrees into a wall along the columns keeps its part along the
    wall (2.5 of 5 cells), never ends inside an obstacle, reports the collision, and moves the
    exact odometry the same way; head-on (nothing along the wall) it stays. Off (the default), the
    same move stays where it was."""
    from roomseg_jax.sim.maps_io import extrude
    free = np.zeros((40, 60), bool)
    free[2:38, 2:58] = True
    scene = extrude(free)
    batch = stack_scenes([scene, scene])
    # 1.1 cells of room between the robot's disk (3.6 cells) and the wall below (row 38)
    starts = np.array([[33.3, 20.5, math.radians(60)], [33.3, 40.5, math.radians(90)]], np.float32)
    fwd = jnp.array([Action.FORWARD, Action.FORWARD])
    for slide in (False, True):
        params = EnvParams(camera=CameraIntrinsics(width=32, height=32), slide=slide)
        state, _ = env.reset(params, jax.random.PRNGKey(0), batch, starts)
        st, obs = env.step(params, batch, state, fwd)
        pose = np.asarray(st.pose)
        assert bool(obs.collided.all())
        np.testing.assert_allclose(pose[1], starts[1], atol=1e-6)            # head-on: stays
        np.testing.assert_allclose(np.asarray(st.odom), pose, atol=1e-5)
        for p in pose:
            assert not bool(env.collides(scene, jnp.asarray(p[:2]), params.robot_radius_m / 0.05))
        if slide:
            np.testing.assert_allclose(pose[0, :2], [33.3, 20.5 + 5 * math.cos(math.radians(60))], atol=1e-4)
        else:
            np.testing.assert_allclose(pose[0], starts[0], atol=1e-6)
