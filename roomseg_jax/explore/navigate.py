"""Device-side navigation rollout: every agent drives to its own goal and scans, all in one jitted call.

One call of the function :func:`make_rollout` builds runs a ``lax.while_loop`` over environment steps
for the whole batch. Each agent cycles: navigate to its goal, then a 360-degree scan (12 right turns),
then wait for the host; the loop returns once ``min_waiting`` live agents wait (the host then
serves only those), when every live agent waits, or after ``max_steps`` steps. Per step and agent:

1. when its plan is ``replan_every`` steps old (each agent's own clock: the plan and its age live in
   ``NavState`` and survive the rollout's return, so where a rollout stops, which depends on the other
   agents, changes no agent's path), after its own collision, on a new goal, and when it
   stands on a cell its plan says is unreachable, each driving agent's geodesic distance to the goal on the
   agent's own map (``roomseg_jax.kernels.geodesic_distance``; obstacles and collision marks
   inflated by ``plan_inflate_cells``, or by ``tight_inflate_cells`` and then without the marks where
   that leaves no path (``planning.plan_field``), unknown counted as free, as the paper's planner; plus the goal's
   ``avoid`` cells: for a frontier goal the room's door walls, so that the path stays in the room and
   the robot does not leave it by a shortcut through a door, which costs an escape) is recomputed
   only for those agents: a 480x480 field costs ~8 ms per agent, so not every step;
2. ``short_term_goal`` picks the best cell within ``stg_radius_cells`` and ``steer_action`` turns
   until the heading error is under 15 degrees, then moves forward (paper Sec. IV-A);
3. a forward move that advances less than ``stuck_frac`` of a step marks the cells ahead as
   blocked (collision marks, kept across rollouts), forces a replan, and starts a recovery: after
   the k-th blocked forward in a row, k turns (alternating sides) then a forced forward;
4. navigation ends within the goal's success radius, when the goal's step budget is spent, or when
   the goal is unreachable on the agent's map; the scan starts on that very step (none when the
   agent never moved for this goal: it stands where it scanned last, ``NavState.scanned``).

Actions are always one of FORWARD / TURN_LEFT / TURN_RIGHT / STOP (int32), never NaN or None;
STOP only holds a waiting (or finished) agent still. Host work happens only between rollouts.
"""

from __future__ import annotations

from typing import Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.config import NavParams
from roomseg_jax.explore.planning import plan_into, run_if

FORWARD, TURN_LEFT, TURN_RIGHT, STOP = 0, 1, 2, 3
_NEW_GOAL_AGE = 1 << 20   # a plan age past any replan_every: plan on the next step


@chex.dataclass
class NavState:
    """Per-agent navigation state (leading axis B). An agent's cycle: navigate (``active``) until its
    goal ends, then scan (``scan_left`` right turns), then wait for the host (``waiting``)."""

    goal: chex.Array        # float32[B, 2] goal (row, col) in cells
    radius: chex.Array      # float32[B] success radius of the goal, cells
    active: chex.Array      # bool[B] driving toward the goal
    budget: chex.Array      # int32[B] movement steps left for this goal
    reached: chex.Array     # bool[B] the last goal ended within its success radius
    scan_left: chex.Array   # int32[B] turns left of the current 360-degree scan (0: not scanning)
    waiting: chex.Array     # bool[B] scan done: waiting for the host's next goal
    scanned: chex.Array     # bool[B] the wait follows a scan (False: the goal ended without a single
                            # move, where the previous scan was taken: that scan's views would recur)
    live: chex.Array        # bool[B] the episode is still running (finished ones stay put)
    collision: chex.Array   # bool[B, H, W] cells found blocked by failed forward moves (persistent)
    avoid: chex.Array       # bool[B, H, W] cells the current goal's path must not cross (the room's door walls)
    moves: chex.Array       # int32[B] actions taken by live agents in the last rollout (moves + turns)
    goal_moves: chex.Array  # int32[B] movement steps spent on the current goal
    bumps: chex.Array       # int32[B] blocked forward moves in a row (recovery: 0 after a good move)
    turns_left: chex.Array  # int32[B] recovery turns still to do before a forced forward move
    plan: chex.Array        # float32[B, H, W] the current goal's distance field (cells; inf: unreachable)
    plan_age: chex.Array    # int32[B] steps since ``plan`` was computed (>= replan_every: plan next step)
    extent: chex.Array      # int32[B, 2] rows, cols of the agent's own map (the grid may be padded
                            # beyond it): the planning window stays inside it
    views: dict             # the current / last scan's views, kept across rollouts (a scan may straddle
                            # two): rgb uint8[B, V, h, w, 3], depth float32[B, V, h, w], view_pose
                            # float32[B, V, 3]; {} without views (V = scan turns)


def init_nav(batch: int, shape: tuple[int, int], scan_turns: int,
             view_shape: tuple[int, int] | None = None, extent=None) -> NavState:
    """Every agent starts with a scan; no collision marks. ``view_shape`` (h, w): the rollout keeps
    the scan views (``make_rollout(view_shape=...)``, the same shape). ``extent`` int[B, 2]: each
    agent's map size within the (padded) ``shape`` (default: ``shape``)."""
    if extent is None:
        extent = np.tile(np.asarray(shape, np.int32), (batch, 1))
    zi = jnp.zeros((batch,), jnp.int32)
    zb = jnp.zeros((batch,), bool)
    views = {}
    if view_shape is not None:
        h, w = view_shape
        views = dict(rgb=jnp.zeros((batch, scan_turns, h, w, 3), jnp.uint8),
                     depth=jnp.zeros((batch, scan_turns, h, w), jnp.float32),
                     view_pose=jnp.zeros((batch, scan_turns, 3), jnp.float32))
    return NavState(goal=jnp.zeros((batch, 2), jnp.float32), radius=jnp.zeros((batch,), jnp.float32),
                    active=zb, budget=zi, reached=zb, scan_left=jnp.full((batch,), scan_turns, jnp.int32),
                    waiting=zb, scanned=zb, live=jnp.ones((batch,), bool),
                    collision=jnp.zeros((batch,) + tuple(shape), bool),
                    avoid=jnp.zeros((batch,) + tuple(shape), bool), moves=zi, goal_moves=zi,
                    bumps=zi, turns_left=zi, plan=jnp.full((batch,) + tuple(shape), jnp.inf, jnp.float32),
                    plan_age=zi, extent=jnp.asarray(extent, jnp.int32).reshape(batch, 2), views=views)


def set_goals(nav: NavState, which: np.ndarray, goals: np.ndarray, budgets: np.ndarray, radius: np.ndarray,
              finished: np.ndarray, clear: np.ndarray | None = None, avoid: np.ndarray | None = None) -> NavState:
    """Host decisions for the agents flagged ``which`` (bool[B]): new goals (float[B, 2] cells) with
    step ``budgets`` (int[B]) and success ``radius`` (float[B], cells), or ``finished`` (bool[B]).
    ``clear`` (bool[B]): forget those agents' collision marks (they may have sealed the agent in).
    ``avoid`` (bool[B, H, W]): cells the new goals' paths must not cross (none where not given)."""
    w = jnp.asarray(which, bool)
    if avoid is not None:
        nav = nav.replace(avoid=jnp.where(w[:, None, None], jnp.asarray(avoid, bool), nav.avoid))
    if clear is not None:
        nav = nav.replace(collision=jnp.where(jnp.asarray(clear, bool)[:, None, None], False, nav.collision))
    fin = jnp.asarray(finished, bool) & w
    go = w & ~fin
    return nav.replace(goal=jnp.where(go[:, None], jnp.asarray(goals, jnp.float32), nav.goal),
                       radius=jnp.where(go, jnp.asarray(radius, jnp.float32), nav.radius),
                       budget=jnp.where(go, jnp.asarray(budgets, jnp.int32), nav.budget),
                       active=jnp.where(w, go, nav.active), reached=jnp.where(w, False, nav.reached),
                       waiting=jnp.where(w, False, nav.waiting), live=nav.live & ~fin,
                       scan_left=jnp.where(w, 0, nav.scan_left),
                       goal_moves=jnp.where(w, 0, nav.goal_moves), bumps=jnp.where(w, 0, nav.bumps),
                       turns_left=jnp.where(w, 0, nav.turns_left),
                       plan_age=jnp.where(go, _NEW_GOAL_AGE, nav.plan_age))  # a new goal plans at once


def _mark_collisions(collision, pose, bumped):
    """``collision`` bool[B, H, W] with the cells 3 and 4 cells straight ahead of each ``bumped``
    agent's pose (float32[B, 3]) marked blocked (narrow: a wide strip seals the passages the recovery
    turns are meant to find). Writes two cells per agent, not whole maps."""
    b, h, w = collision.shape
    ahead = jnp.stack([jnp.sin(pose[:, 2]), jnp.cos(pose[:, 2])], -1)
    rows = jnp.arange(b)
    for f in (3.0, 4.0):
        p = pose[:, :2] + f * ahead
        r = jnp.clip(jnp.floor(p[:, 0]).astype(jnp.int32), 0, h - 1)
        c = jnp.clip(jnp.floor(p[:, 1]).astype(jnp.int32), 0, w - 1)
        collision = collision.at[rows, r, c].max(bumped)
    return collision


def donatable(tree, keep=()):
    """``tree`` with every array leaf that shares its buffer with an earlier leaf (or with a leaf of
    ``keep``, which is not donated) replaced by a copy, so that the whole tree can be donated
    (``make_rollout(..., donate=True)``). Why: jit forwards an input it returns unchanged (a reset's
    ``pose`` and ``odom`` are one start array) and one zeros array may fill several fields; XLA
    refuses to take over one buffer twice."""
    seen = set()

    def key(x):
        try:
            return tuple(s.data.unsafe_buffer_pointer() for s in x.addressable_shards)
        except (AttributeError, RuntimeError):   # not a committed jax array: never shared
            return ("id", id(x))

    for leaf in jax.tree.leaves(keep):
        seen.add(key(leaf))

    def distinct(x):
        k = key(x)
        if k in seen:
            return jnp.copy(x)
        seen.add(k)
        return x
    return jax.tree.map(distinct, tree)


def make_rollout(env_step: Callable, get_pose: Callable, get_obstacle: Callable, params: NavParams,
                 max_steps: int, *, forward_cells: float, scan_turns: int, distance_fn: Callable | None = None,
                 stg_fn: Callable | None = None, steer_fn: Callable | None = None,
                 view_shape: tuple | None = None, axis_name: str | None = None, donate: bool = False) -> Callable:
    """Builds the jitted ``rollout(env_state, nav, scenes, min_waiting) -> (env_state, nav, trace)``.

    ``env_step(scenes, env_state, actions int32[B]) -> (env_state, extras)`` advances the batch
    (``extras``: ``{"rgb", "depth"}`` of the new frames when ``view_shape = (h, w)`` is given, else
    anything; with ``view_shape`` it is called with a fourth argument, ``views`` bool[B]: the agents
    whose rgb is kept, the scanning ones; the others' may be anything);
    ``get_pose(env_state) -> float32[B, 3]``; ``get_obstacle(env_state) -> bool[B, H, W]``.
    The loop runs until at least ``min_waiting`` live agents wait for the host, or every live agent
    waits, or ``max_steps`` steps. ``forward_cells``: one forward step of the world (a move shorter
    than ``stuck_frac`` of it is a collision); ``scan_turns``: turns of a 360-degree scan. ``trace``: ``poses float32[max_steps, B, 3]`` after each step,
    ``actions int32[max_steps, B]`` (rows past ``n_steps`` are zeros), ``n_steps``; with views also
    ``rgb uint8[B, V, h, w, 3]``, ``depth float32[B, V, h, w]``, ``view_pose float32[B, V, 3]`` of each
    agent's last scan (V = ``scan_turns``; also ``NavState.views``, so a scan that straddles two
    rollouts arrives whole: the NavState must come from ``init_nav(..., view_shape)``). The kernels
    default to ``roomseg_jax.kernels``. ``axis_name``: the batch is split over this ``shard_map`` axis
    (``explore.run.sharding``); the loop's condition then counts the whole batch (``lax.psum``).
    ``donate``: the call takes over ``env_state`` and ``nav`` (their buffers become the outputs', so the
    loop updates the maps and plans in place instead of copying every map of the batch at each call;
    the caller must not use the arrays it passed in again).
    """
    if distance_fn is None or stg_fn is None or steer_fn is None:
        from roomseg_jax import kernels
        distance_fn = distance_fn or kernels.geodesic_distance
        stg_fn = stg_fn or kernels.short_term_goal
        steer_fn = steer_fn or kernels.steer_action
    def replan_b(need, obstacle_fn, nav, pose, dist):
        """float32[B, H, W]: new fields for the agents flagged ``need`` (bool[B]), the old ones
        elsewhere. A loop over the agents with a :func:`run_if` each skips the others for real (vmapped,
        every agent would plan) and writes the new fields into ``dist`` in place (a ``lax.map`` would
        build a new [B, H, W] array, then copy it: docs/DECISIONS.md 8.8)."""
        def one(b, d):
            plan = lambda d: plan_into(d, b, lambda: obstacle_fn()[b], nav.collision[b], nav.goal[b],  # noqa: E731
                                       pose[b], params, distance_fn, nav.avoid[b], nav.extent[b])
            return run_if(need[b], plan, d)
        return jax.lax.fori_loop(0, need.shape[0], one, dist)
    stg_b = jax.vmap(lambda d, p: stg_fn(d, p, params.stg_radius_cells))
    steer_b = jax.vmap(lambda p, t: steer_fn(p, t, params.turn_threshold_rad))

    def store(buf, idx, scanning, frame):
        """buf[b, idx[b]] = frame[b] for the scanning agents."""
        rows = jnp.arange(buf.shape[0])
        old = buf[rows, idx]
        keep = scanning.reshape((-1,) + (1,) * (frame.ndim - 1))
        return buf.at[rows, idx].set(jnp.where(keep, frame.astype(buf.dtype), old))

    def rollout(env_state, nav: NavState, scenes, min_waiting):
        pose0 = get_pose(env_state)
        b = pose0.shape[0]
        trace = dict(poses=jnp.zeros((max_steps, b, 3), jnp.float32),
                     actions=jnp.zeros((max_steps, b), jnp.int32))
        if view_shape is not None:
            if set(nav.views) != {"rgb", "depth", "view_pose"}:
                raise ValueError("the rollout keeps scan views: make its NavState with "
                                 f"init_nav(..., view_shape={tuple(view_shape)})")
            # the views are stored into nav.views, which carries the views so far of a scan the last
            # rollout stopped in (it returns once enough agents wait), so a scan arrives whole
        nav = nav.replace(moves=jnp.zeros_like(nav.moves))

        def cond(carry):
            t, _, nav, *_ = carry
            n_wait = jnp.sum(nav.waiting & nav.live)
            busy = jnp.any(nav.live & ~nav.waiting)
            if axis_name is not None:  # every device stops on the same step, as one device would
                n_wait = jax.lax.psum(n_wait, axis_name)
                busy = jax.lax.psum(busy.astype(jnp.int32), axis_name) > 0
            return (t < max_steps) & busy & (n_wait < min_waiting)

        def body(carry):
            t, env_state, nav, trace = carry
            dist = nav.plan
            pose = get_pose(env_state)
            r = jnp.clip(pose[:, 0].astype(jnp.int32), 0, dist.shape[1] - 1)
            c = jnp.clip(pose[:, 1].astype(jnp.int32), 0, dist.shape[2] - 1)
            # an agent that drifted into the inflation margin since the last plan sees inf: replan
            # first (the new plan keeps its own cell traversable), give up only if it stays inf
            lost = nav.active & ~jnp.isfinite(dist[jnp.arange(b), r, c])
            # each agent on its own clock (its plan's age), not the rollout's step count
            need = nav.active & ((nav.plan_age >= params.replan_every) | lost)
            # the obstacle maps (a pass over every map) only on the steps where some agent plans
            dist = run_if(jnp.any(need), lambda d: replan_b(need, lambda: get_obstacle(env_state), nav, pose, d), dist)
            here = dist[jnp.arange(b), r, c]
            near = jnp.linalg.norm(pose[:, :2] - nav.goal, axis=-1) <= nav.radius
            active = nav.active & ~near & (nav.budget > 0) & jnp.isfinite(here)
            ended = nav.active & ~active            # goal over: the scan starts this very step
            # unless the robot never moved for this goal: it stands where it scanned last, so the 12
            # turns would render the same views again (a goal unreachable on its map, or already near)
            unscanned = ended & (nav.goal_moves == 0)
            scan_left = jnp.where(ended & ~unscanned, scan_turns, nav.scan_left)
            scanning = (scan_left > 0) & nav.live & ~active
            target = stg_b(dist, pose)
            act = steer_b(pose, target).astype(jnp.int32)
            # an active agent never idles: a STOP from the planner (no better cell near) becomes a turn
            act = jnp.where(act == STOP, TURN_LEFT, act)
            # recovery after the k-th blocked forward in a row: k turns (left for odd k, right for even),
            # then a forced forward: the headings h-30, h+30, h-60, ... are tried in turn (30-degree
            # turns cannot follow a narrow passage the planner's heading misses)
            recovering = nav.turns_left > 0
            forced = (nav.bumps > 0) & ~recovering
            rec_turn = jnp.where(nav.bumps % 2 == 1, TURN_LEFT, TURN_RIGHT)
            act = jnp.where(recovering, rec_turn, jnp.where(forced, FORWARD, act))
            act = jnp.where(active, act, jnp.where(scanning, TURN_RIGHT, STOP))
            # the frames of the scanning agents are the only ones kept: the others' render depth only
            env_state, extras = (env_step(scenes, env_state, act, scanning) if view_shape is not None
                                 else env_step(scenes, env_state, act))
            new_pose = get_pose(env_state)
            views = nav.views
            if view_shape is not None:
                idx = jnp.clip(scan_turns - scan_left, 0, scan_turns - 1)
                views = dict(rgb=store(views["rgb"], idx, scanning, extras["rgb"]),
                             depth=store(views["depth"], idx, scanning, extras["depth"]),
                             view_pose=store(views["view_pose"], idx, scanning, new_pose))
            moved = jnp.linalg.norm(new_pose[:, :2] - pose[:, :2], axis=-1)
            tried = active & (act == FORWARD)
            bumped = tried & (moved < params.stuck_frac * forward_cells)
            collision = _mark_collisions(nav.collision, pose, bumped)
            bumps = jnp.where(bumped, jnp.minimum(nav.bumps + 1, 6), jnp.where(tried, 0, nav.bumps))
            turns_left = jnp.where(bumped, bumps, jnp.where(active & recovering, nav.turns_left - 1, nav.turns_left))
            scan_left = scan_left - scanning.astype(jnp.int32)
            nav = nav.replace(active=active, reached=jnp.where(ended, near, nav.reached), collision=collision,
                              budget=nav.budget - active.astype(jnp.int32), scan_left=scan_left,
                              waiting=nav.waiting | (scanning & (scan_left == 0)) | unscanned,
                              scanned=jnp.where(ended, ~unscanned, nav.scanned | scanning),
                              moves=nav.moves + (active | scanning).astype(jnp.int32),
                              goal_moves=nav.goal_moves + active.astype(jnp.int32),
                              bumps=jnp.where(active, bumps, 0), turns_left=jnp.where(active, turns_left, 0),
                              plan=dist,
                              # a collision plans again on the next step
                              plan_age=jnp.where(bumped, _NEW_GOAL_AGE, jnp.where(need, 1, nav.plan_age + 1)),
                              views=views)
            trace = dict(trace, poses=trace["poses"].at[t].set(new_pose), actions=trace["actions"].at[t].set(act))
            return t + 1, env_state, nav, trace

        carry = (jnp.int32(0), env_state, nav, trace)
        t, env_state, nav, trace = jax.lax.while_loop(cond, body, carry)
        return env_state, nav, dict(trace, **nav.views, n_steps=t)

    return jax.jit(rollout, donate_argnums=(0, 1) if donate else ())
