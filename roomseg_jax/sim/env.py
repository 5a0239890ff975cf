"""The batched environment: B agents in B scenes (or one shared scene), Habitat-style actions.

``reset(params, key, scenes, starts)`` / ``step(params, scenes, state, actions)`` / ``scan(...)``.
One step (all agents at once, one jitted call): move with collision checks (robot disk of
``robot_radius_m`` against walls, furniture, closed doors and padding; a blocked forward move
leaves the agent in place), render RGB-D + surface ids at the true pose, add depth to the agent's
map with the projection kernel at the odometry pose, and to the wall-only map from the top 3/5 of
the frame (low furniture dropped, for door pairing; paper Sec. III-A-2). Odometry is exact unless
``motion_noise_m`` / ``turn_noise_deg`` are set (then the true motion is noisy and the odometry
is the commanded one); ``depth_noise`` adds relative Gaussian noise to depth. Paper constants:
forward 0.25 m, turns 30 deg, sensor range 3 m (Sec. IV-A); 1000 steps (the cap of the authors' released code).
"""

from __future__ import annotations

import enum
import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
from scipy import ndimage

from roomseg_jax.config import EnvParams
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.kernels import projection as P
from roomseg_jax.kernels.projection import AgentMap, explored_map, init_agent_map
from roomseg_jax.kernels.render import render_batch
from roomseg_jax.sim.scene import CELL_M, CLEARANCE_M, Scene, passable

class Action(enum.IntEnum):
    FORWARD = 0
    TURN_LEFT = 1   # heading - turn_deg
    TURN_RIGHT = 2  # heading + turn_deg
    STOP = 3


@chex.dataclass
class EnvState:
    """Batched state (leading axis B on every field)."""

    pose: chex.Array        # float32[B, 3] true (row, col, heading), cells and radians
    odom: chex.Array        # float32[B, 3] odometry pose the agent believes (== pose without noise)
    amap: AgentMap          # AgentMap[B] map built from depth (hits float32[B, H, W, 3], seen_free bool[B, H, W])
    wall_map: AgentMap      # AgentMap[B] the same from the top 3/5 of each frame only
    explorable: chex.Array  # bool[B, H, W] free cells connected to the start (coverage denominator)
    n_explorable: chex.Array  # int32[B] explorable cells
    n_explored: chex.Array  # int32[B] explored & explorable cells (kept up to date in a window per step)
    steps: chex.Array       # int32[B] actions taken
    done: chex.Array        # bool[B] STOP taken
    key: chex.Array         # uint32[B, 2] one PRNG key per agent (noise), advanced only by its own actions


@chex.dataclass
class Observation:
    rgb: chex.Array         # uint8[B, h, w, 3]
    depth: chex.Array       # float32[B, h, w] planar metres (noisy when depth_noise > 0)
    surface: chex.Array     # int32[B, h, w] surface row per pixel (Scene.surface_* tables)
    pose: chex.Array        # float32[B, 3] odometry pose of the frame
    collided: chex.Array    # bool[B] the last forward move was blocked
    coverage: chex.Array    # float32[B] explored & explorable / explorable
    done: chex.Array        # bool[B]


def _scene_axis(scenes: Scene):
    """vmap axis of the scene: 0 when batched [B, H, W], None when one scene is shared."""
    return 0 if scenes.top_m.ndim == 3 else None


def _obstacle_at(scene: Scene, rows: chex.Array, cols: chex.Array) -> chex.Array:
    """bool[...]: the cells block the robot (off the grid blocks too)."""
    H, W = scene.top_m.shape
    inside = (rows >= 0) & (rows < H) & (cols >= 0) & (cols < W)
    r, c = jnp.clip(rows, 0, H - 1), jnp.clip(cols, 0, W - 1)
    free = scene.valid[r, c] & ((scene.top_m[r, c] <= 0) | (scene.bottom_m[r, c] >= CLEARANCE_M))
    return ~inside | ~free


def collides(scene: Scene, position: chex.Array, radius_cells: float) -> chex.Array:
    """bool[]: the robot disk at ``position`` float32[2] (cells) overlaps an obstacle cell (one scene)."""
    k = int(math.ceil(radius_cells)) + 1
    off = jnp.arange(-k, k + 1)
    rows = jnp.floor(position[0]).astype(jnp.int32) + off[:, None]
    cols = jnp.floor(position[1]).astype(jnp.int32) + off[None, :]
    dr = jnp.maximum(jnp.maximum(rows - position[0], position[0] - (rows + 1)), 0.0)
    dc = jnp.maximum(jnp.maximum(cols - position[1], position[1] - (cols + 1)), 0.0)
    near = dr * dr + dc * dc < radius_cells * radius_cells
    return jnp.any(near & _obstacle_at(scene, rows, cols))


def _move(params: EnvParams, scene: Scene, pose, odom, action, done, key):
    """One agent's motion. Returns (pose, odom, collided)."""
    turn = math.radians(params.turn_deg)
    k_pos, k_turn = jax.random.split(key)
    d_heading = jnp.select([action == Action.TURN_LEFT, action == Action.TURN_RIGHT], [-turn, turn], 0.0)
    step = params.forward_m / CELL_M
    fwd = action == Action.FORWARD
    true_heading = pose[2] + d_heading
    if params.turn_noise_deg > 0:
        true_heading += jax.random.normal(k_turn) * math.radians(params.turn_noise_deg) * (action != Action.STOP)
    direction = jnp.array([jnp.sin(pose[2]), jnp.cos(pose[2])])
    target = pose[:2] + direction * step
    if params.motion_noise_m > 0:
        target += jax.random.normal(k_pos, (2,)) * (params.motion_noise_m / CELL_M)
    radius = params.robot_radius_m / CELL_M

    def free_to(end):
        return ~(collides(scene, 0.5 * (pose[:2] + end), radius) | collides(scene, end, radius))

    blocked = ~free_to(target)
    odom_dir = jnp.array([jnp.sin(odom[2]), jnp.cos(odom[2])])
    odom_xy = odom[:2] + odom_dir * step
    if params.slide:
        # the move's part along the rows or along the columns, whichever is free and longer: the
        # robot slides along the (axis-aligned) wall it meets, as Habitat's agents do
        delta = target - pose[:2]
        rows_only, cols_only = pose[:2] + delta * jnp.array([1.0, 0.0]), pose[:2] + delta * jnp.array([0.0, 1.0])
        ok_r, ok_c = free_to(rows_only) & (jnp.abs(delta[0]) > 0.5), free_to(cols_only) & (jnp.abs(delta[1]) > 0.5)
        take_r = ok_r & (~ok_c | (jnp.abs(delta[0]) >= jnp.abs(delta[1])))
        slid = jnp.where(take_r, rows_only, cols_only)
        can_slide = blocked & (ok_r | ok_c)
        target = jnp.where(can_slide, slid, target)
        # the odometry takes the same part of the commanded step, in the robot's own frame
        local = jnp.where(take_r, jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0])) * delta
        c, s_ = jnp.cos(odom[2] - pose[2]), jnp.sin(odom[2] - pose[2])
        odom_xy = jnp.where(can_slide, odom[:2] + jnp.array([c * local[0] + s_ * local[1],
                                                            -s_ * local[0] + c * local[1]]), odom_xy)
        moved = fwd & (~blocked | can_slide) & ~done
    else:
        moved = fwd & ~blocked & ~done
    new_xy = jnp.where(moved, target, pose[:2])
    new_pose = jnp.where(done, pose, jnp.concatenate([new_xy, true_heading[None]]))
    new_odom = jnp.concatenate([jnp.where(moved, odom_xy, odom[:2]),
                                jnp.where(done, odom[2], odom[2] + d_heading)[None]])
    return new_pose, new_odom, fwd & blocked & ~done


def _sense(params: EnvParams, scenes: Scene, state: EnvState, key, views=None):
    """Renders every agent, adds noise, updates both maps and the explored count. ``views`` bool[B]
    (optional): the agents whose rgb and surface frames are wanted (the others: zeros, depth only;
    ``render_batch``). Done agents (``state.done``) sense nothing: their frames are zeros, not
    rendered. Returns (state, rgb, depth, surface)."""
    cam = params.camera
    # done agents are not rendered: their all-zero frame (depth 0 is ignored, noise keeps it 0)
    # projects nothing, so their maps stay as they are
    rgb, depth, surface = render_batch(scenes.render_arrays(), state.pose, cam, CELL_M, views, skip=state.done)
    if params.depth_noise > 0:   # static: no random draws at all in the exact default
        # one key per agent: an agent's noise never depends on its slot or on the batch's size
        depth = depth * (1.0 + params.depth_noise * jax.vmap(lambda k: jax.random.normal(k, depth.shape[1:]))(key))
    rows = jnp.arange(cam.height) < int(round(params.wall_fraction * cam.height))
    wall_mask = jnp.broadcast_to(rows[:, None], (cam.height, cam.width))

    shape = state.explorable.shape[1:]
    kw = dict(sensor_range_m=params.sensor_range_m, cell_m=CELL_M, stride=params.stride)

    origins, size = jax.vmap(lambda p: P.map_window(p, shape, cam, params.sensor_range_m, CELL_M)[0])(state.odom), \
        P.map_window(state.odom[0], shape, cam, params.sensor_range_m, CELL_M)[1]
    # one frame changes only a window of each map: cut the windows out, project into them, count,
    # write them back in place (the maps are donated). Cuts and pastes one agent at a time: vmapped,
    # they would be gathers / scatters of every cell; one loop doing both copies every map per
    # iteration (XLA won't update in place a buffer that the same iteration also reads).
    def cut(b):
        at = (b, origins[0][b], origins[1][b])
        near = jax.lax.dynamic_slice(state.explorable, at, (1,) + size)[0]
        return P.slice_window(state.amap, at, size), P.slice_window(state.wall_map, at, size), near

    win, wall_win, near = jax.lax.map(cut, jnp.arange(depth.shape[0]))

    geometry = jax.vmap(lambda d, p: P.frame_geometry(d, p, cam, CELL_M))(depth, state.odom)   # shared by both maps
    new = P.project_into_windows(win, origins, shape, geometry, state.odom, cam, **kw)
    new_wall = P.project_into_windows(wall_win, origins, shape, geometry, state.odom, cam, pixel_mask=wall_mask,
                                      tall_band_m=tuple(params.tall_band_m), **kw)
    before = jax.vmap(_explored_count)(win, near)
    # the pastes wait for every read of the old windows (``+ 0 * before``): a read XLA fused into a
    # later op would reach into the whole old map after the paste wrote it, and XLA would then copy
    # both maps on every step (it did at batch 1, where the cut above is inlined)
    tie = before.astype(jnp.float32) * 0.0
    new = new.replace(hits=new.hits + tie[:, None, None, None], seen_free=new.seen_free | (tie > 0)[:, None, None])

    def paste(b, maps):
        at = (b, origins[0][b], origins[1][b])
        pick = lambda w: jax.tree.map(lambda x: x[b], w)  # noqa: E731
        return P.update_window(maps[0], pick(new), at), P.update_window(maps[1], pick(new_wall), at)

    amap, wall_map = jax.lax.fori_loop(0, depth.shape[0], paste, (state.amap, state.wall_map))
    after = jax.lax.map(lambda b: _explored_count(P.slice_window(amap, (b, origins[0][b], origins[1][b]), size), near[b]),
                        jnp.arange(depth.shape[0]))
    return state.replace(amap=amap, wall_map=wall_map, n_explored=state.n_explored + after - before), rgb, depth, surface


def _explored_count(window: AgentMap, explorable) -> chex.Array:
    """int32[]: explored & explorable cells of a map window (one agent)."""
    return jnp.sum(explored_map(window) & explorable, dtype=jnp.int32)


def _coverage(state: EnvState) -> chex.Array:
    return state.n_explored / jnp.maximum(state.n_explorable, 1)


def _step(params: EnvParams, scenes: Scene, state: EnvState, actions, views=None):
    split = jax.vmap(lambda k: jax.random.split(k, 3))(state.key)      # [B, 3, 2]: per agent
    # an agent that holds still (STOP, or done) keeps its key: its later noise does not depend on
    # how long it waited for the others
    acting = (actions != Action.STOP) & ~state.done
    key = jnp.where(acting[:, None], split[:, 0], state.key)
    pose, odom, collided = jax.vmap(lambda sc, p, o, a, d, k: _move(params, sc, p, o, a, d, k),
                                    in_axes=(_scene_axis(scenes), 0, 0, 0, 0, 0))(
        scenes, state.pose, state.odom, actions, state.done, split[:, 1])
    steps = state.steps + (~state.done).astype(jnp.int32)
    k_sense = split[:, 2]
    state = state.replace(pose=pose, odom=odom, key=key)
    state, rgb, depth, surface = _sense(params, scenes, state, k_sense, views)
    done = state.done | (actions == Action.STOP)
    state = state.replace(steps=steps, done=done)
    obs = Observation(rgb=rgb, depth=depth, surface=surface, pose=state.odom, collided=collided,
                      coverage=_coverage(state), done=done)
    return state, obs


_step_jit = jax.jit(_step, static_argnums=0)
_step_donating = jax.jit(_step, static_argnums=0, donate_argnums=2)   # reuses the state's map buffers


def _reset(params: EnvParams, key, scenes: Scene, starts, explorable):
    B = starts.shape[0]
    H, W = scenes.top_m.shape[-2:]
    amap = jax.tree.map(lambda a: jnp.broadcast_to(a, (B,) + a.shape), init_agent_map(H, W))
    state = EnvState(pose=starts, odom=starts, amap=amap, wall_map=amap, explorable=explorable,
                     n_explorable=explorable.sum(axis=(1, 2), dtype=jnp.int32), n_explored=jnp.zeros(B, jnp.int32),
                     steps=jnp.zeros(B, jnp.int32), done=jnp.zeros(B, bool), key=key)
    state, rgb, depth, surface = _sense(params, scenes, state, jax.vmap(lambda k: jax.random.fold_in(k, 1))(key))
    obs = Observation(rgb=rgb, depth=depth, surface=surface, pose=state.odom, collided=jnp.zeros(B, bool),
                      coverage=_coverage(state), done=state.done)
    return state, obs


_reset_jit = jax.jit(_reset, static_argnums=0)


def check_starts(scenes: Scene, starts: np.ndarray, robot_radius_m: float = 0.18) -> None:
    """Raises ValueError when a start (row, col, heading) is off the map or the robot disk there
    overlaps a wall, furniture or a closed door (host side, before tracing)."""
    starts = np.asarray(starts, np.float64)
    if starts.ndim != 2 or starts.shape[1] != 3:
        raise ValueError(f"starts must be float[B, 3] (row, col, heading), got shape {starts.shape}")
    batched = _scene_axis(scenes) == 0
    if batched and scenes.top_m.shape[0] != starts.shape[0]:
        raise ValueError(f"{scenes.top_m.shape[0]} scenes but {starts.shape[0]} starts")
    H, W = scenes.top_m.shape[-2:]
    for i, (r, c, _) in enumerate(starts):
        scene = jax.tree.map(lambda a: a[i], scenes) if batched else scenes
        if not (0 <= r < H and 0 <= c < W):
            raise ValueError(f"start {i} at cell ({r:.1f}, {c:.1f}) is off the {H}x{W} map")
        if bool(collides(scene, jnp.asarray([r, c], jnp.float32), robot_radius_m / CELL_M)):
            raise ValueError(f"start {i} at cell ({r:.1f}, {c:.1f}) is inside a wall or obstacle "
                             f"(robot radius {robot_radius_m} m)")


def _explorable(scenes: Scene, starts: np.ndarray) -> np.ndarray:
    """bool[B, H, W]: passable cells 8-connected to each start (host side, once per episode)."""
    free = np.asarray(passable(scenes))
    out = []
    for i, (r, c, _) in enumerate(np.asarray(starts)):
        f = free[i] if free.ndim == 3 else free
        labels, _ = ndimage.label(f, structure=np.ones((3, 3), bool))
        out.append(labels == labels[int(r), int(c)])
    return np.stack(out)


def agent_keys(key, ids) -> jax.Array:
    """uint32[B, 2]: one PRNG key per episode, ``fold_in(key, id)`` for each episode id (int[B]), so
    that an episode's noise depends on (key, id) only, not on its batch slot or neighbours."""
    return jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.asarray(ids, jnp.uint32))


def reset(params: EnvParams, key, scenes: Scene, starts):
    """Starts B episodes. scenes: a batched Scene [B, ...] (``stack_scenes``) or one Scene shared by
    all agents; starts: float32[B, 3] (row, col, heading) in cells and radians; ``key``: one PRNG key
    per agent (uint32[B, 2], e.g. :func:`agent_keys` of the episode ids) or one key for the batch
    (then agent b gets ``fold_in(key, b)``). Returns (state, obs)."""
    starts = np.asarray(starts, np.float32)
    check_starts(scenes, starts, params.robot_radius_m)
    key = jnp.asarray(key)
    if key.ndim == 1:
        key = agent_keys(key, np.arange(starts.shape[0]))
    if key.shape != (starts.shape[0], 2):
        raise ValueError(f"reset: key must be uint32[2] or uint32[B={starts.shape[0]}, 2], got shape {key.shape}")
    return _reset_jit(params, key, scenes, jnp.asarray(starts), jnp.asarray(_explorable(scenes, starts)))


def step(params: EnvParams, scenes: Scene, state: EnvState, actions, donate: bool = False, views=None):
    """One action per agent (int32[B], ``Action``); done agents stay put. Returns (state, obs).

    ``donate=True`` hands the old state's buffers to the new state (the maps are updated in place,
    not copied); the old ``state`` must not be used afterwards. ``views`` bool[B] (optional, may be
    traced): the agents whose ``obs.rgb`` / ``obs.surface`` are wanted; the others get zeros there
    and skip the renderer's surface lookups (depth, maps and poses are the same bit for bit)."""
    actions = jnp.asarray(actions, jnp.int32)
    if actions.shape != state.steps.shape:
        raise ValueError(f"actions must be int32[{state.steps.shape[0]}], got shape {actions.shape}")
    if views is not None and jnp.shape(views) != state.steps.shape:
        raise ValueError(f"views must be bool[{state.steps.shape[0]}], got shape {jnp.shape(views)}")
    return (_step_donating if donate else _step_jit)(params, scenes, state, actions, views)


def _scan(params: EnvParams, scenes: Scene, state: EnvState):
    turn = jnp.full(state.steps.shape, Action.TURN_RIGHT, jnp.int32)

    def body(st, _):
        st, obs = _step(params, scenes, st, turn)
        return st, (obs.rgb, obs.depth, obs.surface, obs.pose)

    state, (rgb, depth, surface, pose) = jax.lax.scan(body, state, None, length=params.scan_views)
    views = dict(rgb=jnp.moveaxis(rgb, 0, 1), depth=jnp.moveaxis(depth, 0, 1),
                 surface=jnp.moveaxis(surface, 0, 1), pose=jnp.moveaxis(pose, 0, 1))
    return state, views


_scan_jit = jax.jit(_scan, static_argnums=0)
_scan_donating = jax.jit(_scan, static_argnums=0, donate_argnums=2)


def scan(params: EnvParams, scenes: Scene, state: EnvState, donate: bool = False):
    """A 360-degree scan: 12 right turns of 30 deg (12 steps). Returns (state, views) with
    rgb uint8[B, 12, h, w, 3], depth float32[B, 12, h, w], surface int32[B, 12, h, w], pose float32[B, 12, 3].
    ``donate`` as in ``step``."""
    return (_scan_donating if donate else _scan_jit)(params, scenes, state)
