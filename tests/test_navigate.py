"""Navigation rollout on a toy fully-known world: reaches goals, respects budgets, batches, one compile."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from helpers import bfs_distance, steer, stg

from roomseg_jax.explore import navigate as nv
from roomseg_jax.explore import planning

H = W = 64
FWD = 5.0


def world():
    """A room with an inner wall: the goal behind it needs a detour (bool[H, W], True = obstacle)."""
    obs = np.zeros((H, W), bool)
    obs[:2], obs[-2:], obs[:, :2], obs[:, -2:] = True, True, True, True
    obs[30:33, 2:48] = True  # inner wall from the left, gap on the right
    return obs


@chex.dataclass
class ToyState:
    pose: chex.Array      # float32[B, 3]
    obstacle: chex.Array  # bool[B, H, W] true map (the agent's map, fully known here)


def toy_step(scenes, state, actions):
    """Turn 30 deg or move 5 cells forward unless a cell within 3 cells of the new position is blocked."""
    pose = state.pose
    dh = jnp.where(actions == nv.TURN_LEFT, -np.pi / 6, jnp.where(actions == nv.TURN_RIGHT, np.pi / 6, 0.0))
    heading = pose[:, 2] + dh
    step = jnp.where(actions == nv.FORWARD, FWD, 0.0)
    new_rc = pose[:, :2] + step[:, None] * jnp.stack([jnp.sin(heading), jnp.cos(heading)], -1)

    def free_at(obs, rc):
        rr = jnp.arange(H)[:, None] + 0.5
        cc = jnp.arange(W)[None, :] + 0.5
        return ~jnp.any(obs & ((rr - rc[0]) ** 2 + (cc - rc[1]) ** 2 <= 9.0))

    ok = jax.vmap(free_at)(state.obstacle, new_rc)
    rc = jnp.where(ok[:, None], new_rc, pose[:, :2])
    return state.replace(pose=jnp.concatenate([rc, heading[:, None]], -1))


def kernels_or_toy():
    try:
        from roomseg_jax.kernels import geodesic_distance, short_term_goal, steer_action
        return geodesic_distance, short_term_goal, steer_action
    except (ImportError, AttributeError, ModuleNotFoundError):
        return bfs_distance, stg, steer


TRACES = {"n": 0}


def counted_step(scenes, state, actions):
    TRACES["n"] += 1  # Python side effect: runs once per trace of the rollout, never when cached
    return toy_step(scenes, state, actions), {}


@pytest.fixture(scope="module")
def rollout():
    d, s, st = kernels_or_toy()
    return nv.make_rollout(counted_step, lambda s: s.pose, lambda s: s.obstacle, nv.NavParams(), max_steps=80, forward_cells=FWD, scan_turns=12,
                           distance_fn=d, stg_fn=s, steer_fn=st)


def start(poses, goals, budgets):
    b = len(poses)
    state = ToyState(pose=jnp.asarray(poses, jnp.float32), obstacle=jnp.asarray(np.stack([world()] * b)))
    nav = nv.set_goals(nv.init_nav(b, (H, W), 12), np.ones(b, bool), np.asarray(goals, np.float32),
                       np.asarray(budgets), np.full(b, 10.0), np.zeros(b, bool))
    return state, nav


def test_reaches_a_goal_behind_a_wall(rollout):
    state, nav = start([[10.0, 10.0, 0.0]], [[50.0, 10.0]], [80])
    state, nav, trace = rollout(state, nav, None, np.int32(len(nav.live)))
    assert bool(nav.reached[0]) and not bool(nav.active[0]) and bool(nav.waiting[0])
    assert np.linalg.norm(np.asarray(state.pose[0, :2]) - [50, 10]) <= 10
    n = int(trace["n_steps"])
    acts = np.asarray(trace["actions"])[:n, 0]
    assert set(acts.tolist()) <= {nv.FORWARD, nv.TURN_LEFT, nv.TURN_RIGHT, nv.STOP}
    assert np.isfinite(np.asarray(trace["poses"])).all()
    # it went around the wall's end (col >= 48) rather than through it
    assert np.asarray(trace["poses"])[:n, 0, 1].max() >= 46


def test_budget_and_unreachable_goal(rollout):
    blocked_goal = [31.0, 20.0]  # inside the inner wall
    state, nav = start([[10.0, 10.0, 0.0], [10.0, 10.0, 0.0]], [[50.0, 10.0], blocked_goal], [3, 80])
    # the wall cell itself is a source of the field but not reachable by the robot's disk: make it so
    obs = np.stack([world()] * 2)
    obs[1, 20:45, 2:62] = True  # agent 1's map seals the goal region off
    obs[1, 5:15, 5:15] = False
    state = state.replace(obstacle=jnp.asarray(obs))
    state, nav, trace = rollout(state, nav, None, np.int32(len(nav.live)))
    assert int(nav.goal_moves[0]) == 3 and not bool(nav.reached[0])
    assert int(nav.goal_moves[1]) == 0 and not bool(nav.reached[1])
    # a goal ends with a 12-turn scan, then the agent waits for the host; one it never moved for
    # skips the scan (it stands where it scanned last: the same views again)
    assert np.asarray(nav.waiting).all() and np.asarray(nav.moves).tolist() == [3 + 12, 0]
    assert np.asarray(nav.scanned).tolist() == [True, False]


def test_a_scan_cut_by_the_rollout_cap_keeps_its_first_views():
    """A rollout may return mid-scan (cap, or enough other agents wait): the next one carries on with
    the views so far (``NavState.views``), so the host gets all 12, none blank."""
    def step(scenes, state, actions, views):
        state = toy_step(scenes, state, actions)
        b = state.pose.shape[0]
        depth = jnp.broadcast_to(10.0 + state.pose[:, 2][:, None, None], (b, 2, 2))  # one value per heading
        # rgb only for the frames the rollout asks for (the scanning agents'), as SimEnv does
        rgb = jnp.where(views[:, None, None, None], jnp.uint8(1), jnp.uint8(0))
        return state, {"rgb": jnp.broadcast_to(rgb, (b, 2, 2, 3)), "depth": depth}

    d, s, st = kernels_or_toy()
    ro = nv.make_rollout(step, lambda s: s.pose, lambda s: s.obstacle, nv.NavParams(), max_steps=5, forward_cells=FWD, scan_turns=12,
                         distance_fn=d, stg_fn=s, steer_fn=st, view_shape=(2, 2))
    state = ToyState(pose=jnp.asarray([[10.0, 10.0, 0.0]], jnp.float32), obstacle=jnp.asarray(world()[None]))
    nav = nv.init_nav(1, (H, W), 12, view_shape=(2, 2))   # every agent starts with a scan
    for _ in range(3):                                  # 5 + 5 + 2 turns
        assert not bool(nav.waiting[0])
        state, nav, trace = ro(state, nav, None, np.int32(1))
    assert bool(nav.waiting[0]) and bool(nav.scanned[0])
    depth = np.asarray(trace["depth"])[0, :, 0, 0]
    assert (depth >= 10.0 - np.pi).all() and len(np.unique(depth.round(4))) == 12
    np.testing.assert_array_equal(np.asarray(nav.views["depth"]), np.asarray(trace["depth"]))
    assert (np.asarray(trace["rgb"]) == 1).all()   # every kept view was rendered with its colour
    with pytest.raises(ValueError, match="view_shape"):
        ro(state, nv.init_nav(1, (H, W), 12), None, np.int32(1))


def test_batch_equals_single_and_compiles_once(rollout):
    poses = [[10.0, 10.0, 0.0], [50.0, 50.0, 1.0]]
    goals = [[50.0, 10.0], [10.0, 50.0]]
    s2, n2 = start(poses, goals, [80, 80])
    s2, n2, _ = rollout(s2, n2, None, np.int32(2))
    singles = []
    for p, g in zip(poses, goals):
        s1, n1 = start([p], [g], [80])
        s1, n1, _ = rollout(s1, n1, None, np.int32(1))
        singles.append(np.asarray(s1.pose[0]))
    np.testing.assert_allclose(np.asarray(s2.pose), np.stack(singles), atol=1e-4)
    before = TRACES["n"]
    s3, n3 = start(poses[::-1], goals[::-1], [80, 80])
    rollout(s3, n3, None, np.int32(2))
    assert TRACES["n"] == before  # same shapes, new values: no retrace


def test_avoid_cells_block_the_path(rollout):
    """A goal's ``avoid`` cells (a room's door walls) are not crossed: sealing the wall's open end
    makes the goal unreachable for that agent only (it scans at once); the other still arrives."""
    state, nav = start([[10.0, 10.0, 0.0], [10.0, 10.0, 0.0]], [[50.0, 10.0], [50.0, 10.0]], [80, 80])
    avoid = np.zeros((2, H, W), bool)
    avoid[0, 29:34, 40:W] = True   # agent 0: a 5-cell-thick line over the gap beside the wall
    nav = nv.set_goals(nav, np.ones(2, bool), np.asarray(nav.goal), np.array([80, 80]), np.full(2, 10.0),
                       np.zeros(2, bool), avoid=avoid)
    state, nav, trace = rollout(state, nav, None, np.int32(2))
    assert not bool(nav.reached[0]) and int(nav.goal_moves[0]) == 0
    assert bool(nav.reached[1])


def test_a_goal_inside_the_inflation_margin_is_reachable():
    """In a 5-cell corridor every cell is inside the 3-cell inflation: the robot's own margin disk
    and the goal's (not only its 2.5-cell source disk) must join for a goal 8 cells away to be
    reachable (a door waypoint next to a jamb was an island: its room was never entered)."""
    d, _, _ = kernels_or_toy()
    obs = np.ones((H, W), bool)
    obs[20:25, 5:60] = False                      # the corridor, rows 20-24
    goal, pose = np.array([22.5, 28.5]), np.array([22.5, 20.5, 0.0])
    field = planning.plan_field(jnp.asarray(obs), jnp.zeros((H, W), bool), jnp.asarray(goal, jnp.float32),
                          jnp.asarray(pose, jnp.float32), nv.NavParams(), d)
    assert np.isfinite(np.asarray(field)[22, 20])


def _wall_field(gaps, params=nv.NavParams(), marks=None):
    """plan_field (float[H, W]) from (22.5, 10.5) to (22.5, 50.5) across a wall at columns 30-31
    with openings at the row ranges ``gaps`` [(r0, r1), ...]; ``marks``: collision marks."""
    d, _, _ = kernels_or_toy()
    obs = np.zeros((H, W), bool)
    obs[:, 30:32] = True
    for r0, r1 in gaps:
        obs[r0:r1, 30:32] = False
    marks = np.zeros((H, W), bool) if marks is None else marks
    return np.asarray(planning.plan_field(jnp.asarray(obs), jnp.asarray(marks), jnp.asarray([22.5, 50.5], jnp.float32),
                                    jnp.asarray([22.5, 10.5, 0.0], jnp.float32), params, d))


def test_a_gap_closed_by_the_margin_is_planned_at_the_bare_radius():
    """A wall with a 6-cell gap: the 3-cell planning margin closes it, so without the fallback the
    robot 20 cells away has no path (it stood boxed in, its goals dropped one after another); the
    fallback at ``tight_inflate_cells`` finds the way through. A 12-cell gap keeps the margin plan."""
    margin_only = nv.NavParams(tight_inflate_cells=3)
    assert not np.isfinite(_wall_field([(20, 26)], margin_only)[22, 10])
    tight = _wall_field([(20, 26)])
    assert np.isfinite(tight[22, 10]) and tight[22, 10] < 60
    np.testing.assert_array_equal(_wall_field([(20, 32)]), _wall_field([(20, 32)], margin_only))


def test_collision_marks_are_dropped_only_when_they_seal_every_way():
    """Marks across the near gap of a wall: with a far gap open the plan goes round by it (marks
    kept); with the far gap walled up, the marks seal every way and the plan drops them rather than
    give the goal up (the robot bumped in a narrow passage kept losing its goals, room after room)."""
    marks = np.zeros((H, W), bool)
    marks[16:30, 28] = True                       # across the near gap (rows 18-27)
    round_by = _wall_field([(18, 28), (50, 60)], marks=marks)[22, 10]
    sealed = _wall_field([(18, 28)], marks=marks)[22, 10]
    assert np.isfinite(round_by) and np.isfinite(sealed)
    assert round_by > sealed + 20                 # kept marks: the detour by the far gap


# ----------------------------------------------------------------------------- the planning window
WIN = nv.NavParams(plan_window_cells=48, window_margin_cells=8)


def _windowed(obs, goal, pose, params=WIN, extent=None, marks=None):
    d, _, _ = kernels_or_toy()
    marks = np.zeros(obs.shape, bool) if marks is None else marks
    args = (jnp.asarray(obs), jnp.asarray(marks), jnp.asarray(goal, jnp.float32), jnp.asarray(pose, jnp.float32))
    win = planning.plan_field_windowed(*args, params, d, None, None if extent is None else jnp.asarray(extent))
    return np.asarray(win), np.asarray(planning.plan_field(*args, params, d))


def _rooms(h=96, w=128, seed=0):
    """Random boxes on an open floor with a border wall (bool[h, w], True = obstacle)."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((h, w), bool)
    obs[:2], obs[-2:], obs[:, :2], obs[:, -2:] = True, True, True, True
    for _ in range(25):
        r, c = rng.integers(4, h - 8), rng.integers(4, w - 8)
        obs[r:r + rng.integers(2, 6), c:c + rng.integers(2, 6)] = True
    return obs


def test_a_near_goal_is_planned_in_the_window_and_a_far_one_on_the_whole_map():
    """Issue 16: robot and goal 20 cells apart plan on a 48-cell window: the robot's distance agrees
    with the whole map's (the shortest path stays inside), the field is inf outside the window. A
    goal 90 cells away (no window holds both) gets the whole map's field, bit for bit."""
    obs = _rooms()
    free = np.argwhere(~obs)
    rng = np.random.default_rng(1)
    pose = np.r_[free[rng.integers(len(free))] + 0.5, 0.0]
    near = pose[:2] + np.array([12.0, 16.0])
    near = np.clip(near, 4, np.array(obs.shape) - 5)
    obs[int(near[0]) - 3:int(near[0]) + 4, int(near[1]) - 3:int(near[1]) + 4] = False
    obs[int(pose[0]) - 3:int(pose[0]) + 4, int(pose[1]) - 3:int(pose[1]) + 4] = False
    win, whole = _windowed(obs, near, pose)
    r, c = int(pose[0]), int(pose[1])
    assert np.isfinite(win[r, c]) and abs(win[r, c] - whole[r, c]) <= 0.01 * whole[r, c] + 1e-3
    assert np.isinf(win).sum() > np.isinf(whole).sum() and np.isfinite(win).sum() <= 48 * 48
    far_pose, far_goal = np.array([10.5, 10.5, 0.0]), np.array([85.5, 110.5])
    obs[6:15, 6:15] = False
    obs[81:90, 106:115] = False
    win, whole = _windowed(obs, far_goal, far_pose)
    np.testing.assert_array_equal(win, whole)


def test_a_goal_past_the_first_window_is_planned_on_the_next_size():
    """Robot and goal 70 cells apart on a 96 x 160 map: no 48-cell window holds both, the 96-cell
    one does (``window_levels``): the robot's distance agrees with the whole map's, the field is inf
    outside those 96 columns. With one level the same goal is planned on the whole map, bit for bit."""
    obs = _rooms(96, 160, seed=2)
    pose, goal = np.array([40.5, 30.5, 0.0]), np.array([50.5, 100.5])
    obs[37:44, 27:34] = False
    obs[47:54, 97:104] = False
    win, whole = _windowed(obs, goal, pose)
    r, c = int(pose[0]), int(pose[1])
    assert np.isfinite(win[r, c]) and abs(win[r, c] - whole[r, c]) <= 0.01 * whole[r, c] + 1e-3
    assert 48 * 48 < np.isfinite(win).sum() <= 96 * 96 and np.isinf(win[:, :10]).all()
    one, whole1 = _windowed(obs, goal, pose, params=nv.NavParams(plan_window_cells=48, window_margin_cells=8,
                                                                  window_levels=1))
    np.testing.assert_array_equal(one, whole1)


def test_a_window_without_a_path_falls_back_to_the_whole_map():
    """A wall across the window whose only gap lies outside it: the window holds no path, so the
    whole map plans the detour (the field equals plan_field's)."""
    obs = np.zeros((96, 128), bool)
    obs[:, 60:62] = True
    obs[88:94, 60:62] = False                     # the gap, 60 rows below the robot
    pose, goal = np.array([30.5, 50.5, 0.0]), np.array([30.5, 72.5])
    win, whole = _windowed(obs, goal, pose)
    np.testing.assert_array_equal(win, whole)
    assert np.isfinite(win[30, 50]) and win[30, 50] > 100


def test_a_map_no_bigger_than_the_window_is_planned_whole_and_padding_changes_nothing():
    """A 40 x 44 map under a 48-cell window: the field is plan_field's, bit for bit. The same map
    padded to 96 x 128 (unknown beyond it) with its extent given: the window stays on the map, so the
    field on the map is the same as unpadded."""
    obs = _rooms(40, 44, seed=3)
    pose, goal = np.array([6.5, 6.5, 0.0]), np.array([33.5, 37.5])
    obs[3:10, 3:10] = False
    obs[30:37, 34:41] = False
    win, whole = _windowed(obs, goal, pose)
    np.testing.assert_array_equal(win, whole)
    big = np.zeros((96, 128), bool)
    big[:40, :44] = obs
    padded, _ = _windowed(big, goal, pose, extent=(40, 44))
    np.testing.assert_array_equal(padded[:40, :44], win)


def test_plan_into_writes_only_its_agents_field():
    """``plan_into`` (the rollout's in-place replanning) puts ``plan_field_windowed``'s field into
    ``dist[b]`` bit for bit, windowed or whole, and leaves the other agents' fields as they were."""
    d, _, _ = kernels_or_toy()
    obs = _rooms(seed=4)
    rng = np.random.default_rng()
    free = np.argwhere(~obs)
    for goal_off in ((10.0, 12.0), (60.0, 100.0)):   # one window, then the whole map
        pose = np.r_[free[rng.integers(len(free))] + 0.5, 0.0]
        goal = np.clip(pose[:2] + goal_off, 4, np.array(obs.shape) - 5)
        others = rng.random((3,) + obs.shape).astype(np.float32)
        args = (jnp.asarray(np.zeros(obs.shape, bool)), jnp.asarray(goal, jnp.float32),
                jnp.asarray(pose, jnp.float32), WIN, d, None, None)
        got = np.asarray(planning.plan_into(jnp.asarray(others), 1, lambda: jnp.asarray(obs), *args))
        want = np.asarray(planning.plan_field_windowed(jnp.asarray(obs), *args))
        np.testing.assert_array_equal(got[1], want)
        np.testing.assert_array_equal(got[[0, 2]], others[[0, 2]])


def test_donatable_gives_every_leaf_its_own_buffer():
    """A tree whose leaves share buffers (one zeros array in two fields, jit forwarding an input to
    two outputs) comes back with distinct buffers and the same values; a buffer of ``keep`` is
    copied too; a leaf with a buffer of its own is passed through as it is."""
    z, a, k = jnp.zeros(3), jnp.arange(4.0), jnp.ones(2)
    p, q = jax.jit(lambda x: (x, x))(a)
    tree = dict(u=z, v=z, p=p, q=q, k=k, own=jnp.full(2, 7.0))
    out = nv.donatable(tree, keep=(k,))
    ptrs = [x.unsafe_buffer_pointer() for x in jax.tree.leaves(out)]
    assert len(set(ptrs)) == len(ptrs) and k.unsafe_buffer_pointer() not in ptrs
    for name in tree:
        np.testing.assert_array_equal(out[name], tree[name])
    assert out["own"] is tree["own"]


def test_run_if_applies_its_branch_only_where_asked():
    """``run_if(pred, fn, x)`` is ``fn(x)`` or ``x``, jitted and vmapped alike (the per-agent and
    per-window branches of the rollout's replanning)."""
    rng = np.random.default_rng()
    x = jnp.asarray(rng.normal(size=(3, 5)), jnp.float32)
    fn = lambda v: v.at[1].set(v[1] * 2.0 + 1.0)  # noqa: E731
    run = jax.jit(planning.run_if, static_argnums=1)
    np.testing.assert_array_equal(np.asarray(run(True, fn, x)), np.asarray(fn(x)))
    np.testing.assert_array_equal(np.asarray(run(False, fn, x)), np.asarray(x))
    preds = jnp.asarray([True, False, True])
    got = jax.vmap(lambda p, v: planning.run_if(p, fn, v))(preds, jnp.stack([x, x, x]))
    for k, p in enumerate(np.asarray(preds)):
        np.testing.assert_array_equal(np.asarray(got[k]), np.asarray(fn(x) if p else x))
