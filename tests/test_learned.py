"""The learned exploration baseline (roomseg_jax.learned): PPO step, fused rollout vs host loop,
shipped weights (deterministic, sha256-checked), bad weights refused, finite rollouts.

Tiny world: a 40 x 48 two-room map, a 16 x 16 camera with 90-degree turns (4-view scans), a
32-cell policy window over a 4 x 4 goal grid, B = 2, 2 decision rounds of 4 moves each."""

from __future__ import annotations

import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from roomseg_jax.explore import navigate as nv
from roomseg_jax.explore.types import EpisodeSpec, GoalKind, ScanContext
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.learned import policy as pol
from roomseg_jax.learned import ppo
from roomseg_jax.learned import weights_io as wio
from roomseg_jax.learned.rollout import RolloutConfig, World
from roomseg_jax.learned.selector import LearnedSelector, decide_one, episode_seed
from roomseg_jax.sim import env as sim_env
from roomseg_jax.sim.maps_io import extrude
from roomseg_jax.sim.scene import stack_scenes

TINY = pol.PolicyConfig(win=32, pool=2, grid=4, widths=(4, 8, 8, 8), hidden=8)
ROOMS = """
################################################
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#..............................................#
#..............................................#
#..............................................#
#..............................................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
########################.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#..............................................#
#..............................................#
#..............................................#
#..............................................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
#......................#.......................#
################################################
"""


def _free():
    rows = [r for r in ROOMS.strip().splitlines()]
    return np.array([[ch == "." for ch in r] for r in rows], bool)


@pytest.fixture(scope="module")
def tiny():
    """(world, scenes, starts, params) of the tiny setting (compiled once for the module)."""
    scene = extrude(_free(), seed=0, name="tiny")
    scenes = stack_scenes([scene, scene])
    starts = np.array([[10.5, 10.5, 0.0], [30.5, 35.5, 1.0]], np.float32)
    env = sim_env.EnvParams(camera=CameraIntrinsics(width=16, height=16), stride=1, turn_deg=90.0,
                            sensor_range_m=1.5)
    world = World(env_params=env, nav_params=nv.NavParams(), policy_cfg=TINY,
                  cfg=RolloutConfig(rounds=2, goal_steps=4))
    params = pol.init_params(jax.random.PRNGKey(0), TINY)
    return world, scenes, starts, params


@pytest.fixture(scope="module")
def fused(tiny):
    """(start state, final state, trajectory) of one jitted training rollout."""
    world, scenes, starts, params = tiny
    ep0 = world.start(jax.random.PRNGKey(1), scenes, starts)
    ep1, traj = world.train_rollout(params, ep0, scenes, jax.random.PRNGKey(2))
    return ep0, ep1, traj


def test_fused_rollout_equals_host_loop(tiny, fused):
    """Round by round on the host (the policy, then set_goals, then the planner's own jitted loop,
    one call each) gives the same inputs, actions, goals, env actions and rewards; replaying the env actions one step at a time gives the same maps."""
    world, scenes, starts, params = tiny
    ep0, ep1, traj = fused
    ep = world.start(jax.random.PRNGKey(1), scenes, starts)
    for k, key in enumerate(world.round_keys(jax.random.PRNGKey(2))):
        d = world.decide_jit(params, ep, key)
        np.testing.assert_array_equal(np.asarray(d["action"]), np.asarray(traj.action[k]))
        np.testing.assert_allclose(np.asarray(d["obs"]), np.asarray(traj.obs[k]), atol=1e-6)
        np.testing.assert_allclose(np.asarray(d["goal"]), np.asarray(traj.goal[k]), atol=1e-5)
        visited, nav = world.orders(ep, d)                      # eager, on the host's side
        env_state, nav, trace = world.planner(ep.env, nav, scenes, jnp.int32(2))
        assert int(trace["n_steps"]) == int(traj.env_steps[k])
        np.testing.assert_array_equal(np.asarray(trace["actions"]), np.asarray(traj.env_actions[k]))
        rec = world.outcome(ep.env.n_explored, env_state, nav)
        np.testing.assert_allclose(np.asarray(rec["reward"]), np.asarray(traj.reward[k]), atol=1e-5)
        ep = ep.replace(env=env_state, nav=nav, visited=visited)
    # the env, one step at a time through the public step (host loop), with the fused rollout's actions
    env_state = ep0.env
    for k in range(world.cfg.rounds):
        for t in range(int(traj.env_steps[k])):
            env_state, _ = world.adapter.step(scenes, env_state, np.asarray(traj.env_actions[k, t]))
    np.testing.assert_allclose(np.asarray(env_state.pose), np.asarray(ep1.env.pose), atol=1e-5)
    host, dev = world.adapter.maps(env_state), world.adapter.maps(ep1.env)
    for name in ("obstacle", "explored", "free"):
        np.testing.assert_array_equal(np.asarray(host[name]), np.asarray(dev[name]), err_msg=name)
    np.testing.assert_array_equal(np.asarray(env_state.n_explored), np.asarray(ep1.env.n_explored))


def test_rollout_finite_and_legal(tiny, fused):
    world, scenes, _, _ = tiny
    _, ep1, traj = fused
    for name in ("obs", "logp", "value", "reward", "gained_m2", "coverage", "goal"):
        assert np.all(np.isfinite(np.asarray(getattr(traj, name)))), name
    a, mask = np.asarray(traj.action), np.asarray(traj.mask)
    assert np.all(np.take_along_axis(mask, a[..., None], -1)), "a masked (illegal) block was chosen"
    goal = np.asarray(traj.goal)
    assert np.all((goal >= 0) & (goal < np.array(scenes.top_m.shape[1:]))), "goal off the map"
    assert np.all(np.asarray(traj.gained_m2) >= 0) and np.all(np.diff(np.asarray(traj.coverage), axis=0) >= 0)
    assert int(np.asarray(traj.steps).sum()) > 0, "the agents never moved"


def test_ppo_update_lowers_loss_on_a_fixed_batch(tiny, fused):
    _, _, _, params = tiny
    traj = fused[2]
    cfg = ppo.PPOConfig(lr=3e-3, epochs=2, minibatches=1)
    adv, ret = ppo.gae(traj.reward, traj.value, cfg.gamma, cfg.lam)
    batch = ppo.flatten(traj, (adv - adv.mean()) / (adv.std() + 1e-8), ret)
    before = float(ppo.loss_fn(params, batch, TINY, cfg)[0])
    state = ppo.init_state(params, cfg)
    for i in range(5):
        state, metrics = ppo.update(state, traj, jax.random.PRNGKey(i), TINY, cfg)
        assert np.isfinite(float(metrics["loss"]))
    after = float(ppo.loss_fn(state.params, batch, TINY, cfg)[0])
    assert after < before, (before, after)
    assert int(state.step) == 5


def test_gae_matches_a_python_loop():
    rng = np.random.default_rng(0)
    r, v = rng.normal(size=(5, 3)).astype(np.float32), rng.normal(size=(5, 3)).astype(np.float32)
    adv, ret = ppo.gae(jnp.asarray(r), jnp.asarray(v), 0.9, 0.8)
    want, a = np.zeros_like(r), np.zeros(3, np.float32)
    for t in reversed(range(5)):
        nv_ = v[t + 1] if t + 1 < 5 else 0.0
        a = r[t] + 0.9 * nv_ - v[t] + 0.9 * 0.8 * a
        want[t] = a
    np.testing.assert_allclose(np.asarray(adv), want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(ret), want + v, rtol=1e-5, atol=1e-5)


# ------------------------------------------------------------------ shipped weights
def _ctx(shape=(200, 220)):
    obstacle = np.zeros(shape, bool)
    obstacle[[0, -1], :] = obstacle[:, [0, -1]] = True
    obstacle[:, 110] = True
    explored = np.zeros(shape, bool)
    explored[60:140, 40:100] = True
    return ScanContext(free=explored & ~obstacle, obstacle=obstacle, explored=explored,
                       robot_rc=np.array([100.5, 70.5]))


def test_shipped_weights_verify_and_are_deterministic():
    params, manifest = wio.load_weights()
    assert (wio.WEIGHTS_DIR / manifest["weights_file"]).stat().st_size < 2_000_000
    assert not set(manifest["train_seeds"]) & {0, 1, 2, 11, 12, 13, 14, 15, *range(100, 113), *range(300, 310)}
    cfg = pol.PolicyConfig.from_dict(manifest["policy"])
    ctx = _ctx()
    visited = np.zeros(ctx.obstacle.shape, bool)
    key = jax.random.PRNGKey(7)
    runs = [decide_one(params, cfg, ctx.obstacle, ctx.explored, visited, ctx.robot_rc, key, False) for _ in range(2)]
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    g = runs[0][1]
    assert 0 <= g[0] < 200 and 0 <= g[1] < 220 and not ctx.obstacle[int(g[0]), int(g[1])]
    # the selector: same episode spec -> same goals; no frontier -> DONE
    spec = EpisodeSpec(k=3, scene=0, start=np.array([100.5, 70.5, 0.0], np.float32))
    goals = []
    for _ in range(2):
        sel = LearnedSelector(spec.start[:2], ctx.obstacle.shape, params, cfg, episode_seed(spec))
        frontier = np.zeros(ctx.obstacle.shape, bool)
        frontier[60, 40:100] = True
        goals.append([sel.select(ctx, None, frontier, None).target_rc for _ in range(3)])
        assert sel.select(ctx, None, np.zeros_like(frontier), None).kind == GoalKind.DONE
    np.testing.assert_array_equal(np.asarray(goals[0]), np.asarray(goals[1]))


def _copy_weights(tmp_path):
    d = tmp_path / "w"
    shutil.copytree(wio.WEIGHTS_DIR, d)
    return d, json.loads((d / "manifest.json").read_text())


def test_tampered_weights_are_rejected(tmp_path):
    d, manifest = _copy_weights(tmp_path)
    f = d / manifest["weights_file"]
    raw = bytearray(f.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    f.write_bytes(bytes(raw))
    with pytest.raises(wio.WeightsError, match=r"sha256 [0-9a-f]{64} != " + manifest["sha256"]) as err:
        wio.load_weights(d)
    assert str(f) in str(err.value)


def test_weights_of_the_wrong_shape_are_rejected(tmp_path):
    d, manifest = _copy_weights(tmp_path)
    params, _ = wio.load_weights()
    bad = jax.tree.map(lambda x: x, params)
    bad["conv2"]["w"] = jnp.zeros((3, 3, 5, bad["conv2"]["w"].shape[-1]), jnp.float32)
    f = d / manifest["weights_file"]
    manifest["sha256"] = wio.save_params(f, bad)   # a consistent manifest: the shape check must catch it
    (d / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(wio.WeightsError, match=r"conv2/w has shape \(3, 3, 5, \d+\), expected \(3, 3, \d+, \d+\)"):
        wio.load_weights(d)
    del bad["conv2"]
    manifest["sha256"] = wio.save_params(f, bad)
    (d / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(wio.WeightsError, match="missing"):
        wio.load_weights(d)


def test_checkpoint_round_trip(tmp_path, tiny):
    _, _, _, params = tiny
    cfg = ppo.PPOConfig()
    state = ppo.init_state(params, cfg).replace(step=jnp.int32(4))
    wio.save_checkpoint(tmp_path / "c.npz", state, dict(done=dict(iterations=4)))
    back, rec = wio.load_checkpoint(tmp_path / "c.npz", ppo.init_state(params, cfg), TINY)
    assert int(back.step) == 4 and rec["done"]["iterations"] == 4
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(back)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
