"""Helpers shared by the test modules (no test module imports another).

- navigation stand-ins for the planner kernels (``bfs_distance``, ``stg``, ``steer``);
- the topology / policy plans (``parse`` a text plan into free cells and doors, ``scan`` one update);
- box maps for the passage tests (``rooms``, ``OPEN_PLAN``);
- the runner's toy world (``ToyEnv``: perfect ray sensing over a text plan; ``make_runner``), which
  stands in for ``roomseg_jax.sim.env`` where a test checks the runner's logic, not the renderer.
"""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
from scipy import ndimage

from roomseg_jax.explore import navigate as nv
from roomseg_jax.config import Config
from roomseg_jax.explore.run.runner import BatchRunner
from roomseg_jax.morphology import draw_segment
from roomseg_jax.explore.types import (
    Door,
    EnvAdapterBase,
    EpisodeSpec,
    MapFrame,
    SceneInfo,
)


def rooms(*boxes, shape=(140, 260)):
    """bool[H, W] free cells: the union of (r0, r1, c0, c1) boxes (cells, 5 cm), walls elsewhere."""
    free = np.zeros(shape, bool)
    for r0, r1, c0, c1 in boxes:
        free[r0:r1, c0:c1] = True
    return free


OPEN_PLAN = rooms((10, 110, 10, 110), (10, 110, 116, 216), (40, 80, 108, 118))   # 2 m wide opening, no door


def door_from(ends, waypoints) -> Door:
    """A door from its end points float[2, 2] and waypoints float[2, 2] (cells)."""
    ends = np.asarray(ends, float)
    return Door(ends[0], ends[1], np.asarray(waypoints, float))


# ----------------------------------------------------------------------------- planner stand-ins
def bfs_distance(trav, sources):
    """Test stand-in for the geodesic kernel: 8-neighbour Bellman-Ford until nothing changes."""
    big = 1e9
    h, w = trav.shape
    d0 = jnp.where(sources & trav, 0.0, big)

    def relax(d):
        p = jnp.pad(d, 1, constant_values=big)
        best = d
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr or dc:
                    nb = p[1 + dr:1 + dr + h, 1 + dc:1 + dc + w] + (1.4142135 if dr and dc else 1.0)
                    best = jnp.minimum(best, nb)
        return jnp.where(trav, best, big)

    d = jax.lax.while_loop(lambda c: c[1], lambda c: (relax(c[0]), jnp.any(relax(c[0]) != c[0])),
                           (d0, jnp.bool_(True)))[0]
    return jnp.where(d >= big, jnp.inf, d)


def stg(dist, pose, radius):
    h, w = dist.shape
    rr = jnp.arange(h)[:, None] + 0.5
    cc = jnp.arange(w)[None, :] + 0.5
    near = (rr - pose[0]) ** 2 + (cc - pose[1]) ** 2 <= radius * radius
    i = jnp.argmin(jnp.where(near, dist, jnp.inf))
    return jnp.stack([i // w + 0.5, i % w + 0.5]).astype(jnp.float32)


def steer(pose, target, thr):
    want = jnp.arctan2(target[0] - pose[0], target[1] - pose[1])
    err = (want - pose[2] + np.pi) % (2 * np.pi) - np.pi
    return jnp.where(jnp.abs(err) < thr, nv.FORWARD, jnp.where(err > 0, nv.TURN_RIGHT, nv.TURN_LEFT))


# ----------------------------------------------------------------------------- topology plans
S = 4  # topology / policy plans: every text cell becomes S x S grid cells

# Rooms A (left), B (right, two doors to A: a loop), C (below B).
TOPO_PLAN = """
#################
#......#........#
#......1........#
#......#........#
#......#........#
#......2........#
#......#........#
##########3######
#...............#
#...............#
#################
"""


def parse(plan: str = TOPO_PLAN):
    """-> free bool[H, W] (scaled by S), doors {name: Door} from the digit cells (door openings)."""
    rows = [r for r in plan.strip("\n").splitlines()]
    txt = np.array([list(r) for r in rows])
    free = np.kron(txt != "#", np.ones((S, S), bool))
    doors = {}
    for name in sorted(set(txt.ravel()) - {"#", "."}):
        (r, c), = np.argwhere(txt == name)
        vertical = txt[r - 1, c] == "#"  # wall runs vertically through the door
        if vertical:
            ends = np.array([[r * S, c * S + S / 2], [(r + 1) * S, c * S + S / 2]], float)
            normal = np.array([0.0, 1.0])
        else:
            ends = np.array([[r * S + S / 2, c * S], [r * S + S / 2, (c + 1) * S]], float)
            normal = np.array([1.0, 0.0])
        mid = ends.mean(0)
        doors[name] = door_from(ends, np.stack([mid - 3 * normal, mid + 3 * normal]))
    return free, doors


def region_from(free, walls, rc):
    lab, _ = ndimage.label(free & ~walls, structure=np.ones((3, 3)))
    return lab == lab[int(rc[0]), int(rc[1])]


def with_distances(recompute):
    """``recompute(walls, seed_rc=None)`` -> (region, frontier) as the runner's, which with
    ``distances=True`` also gives the distances (1 inside region and frontier, inf elsewhere)."""
    def full(walls, seed_rc=None, distances=False):
        region, frontier = recompute(walls, seed_rc)
        return (region, frontier) + ((np.where(region | frontier, 1.0, np.inf),) if distances else ())
    return full


def cell(r, c):
    """Centre of text cell (r, c) in grid cells."""
    return np.array([r * S + S / 2, c * S + S / 2])


def walls_with(topo, shape, new_doors):
    walls = topo.door_walls(shape, 3)
    for d in new_doors:
        draw_segment(walls, d.ends[0], d.ends[1], 3)
    return walls


def scan(topo, free, rc, new_doors):
    """One update as the runner does it: the region from the robot with known + new doors as walls."""
    reg = region_from(free, walls_with(topo, free.shape, new_doors), rc)
    return topo.update(reg, new_doors, rc,
                       region_of=lambda: region_from(free, walls_with(topo, free.shape, new_doors), rc))


# ----------------------------------------------------------------------------- the runner's toy world
TOY_S = 5
TOY_PLAN = """
########################
#......#.......#.......#
#......#.......#.......#
#......1.......2.......#
#......1.......2.......#
#......1.......2.......#
#......#.......#.......#
#......#.......#.......#
##333#####444###########
#......................#
#......................#
#......................#
########################
"""
RAYS, STEP = 180, 0.5
RANGE = 60.0


def toy_plan():
    """-> obstacle bool[H, W], doors float[D, 4], gt int32[H, W] (rooms = free parts without door cells)."""
    txt = np.array([list(r) for r in TOY_PLAN.strip("\n").splitlines()])
    big = lambda m: np.kron(m, np.ones((TOY_S, TOY_S), bool))
    obstacle = big(txt == "#")
    doors = []
    door_cells = np.zeros_like(obstacle)
    for name in "1234":
        cells = np.argwhere(txt == name)
        (r0, c0), (r1, c1) = cells.min(0), cells.max(0)
        if c0 == c1:  # vertical wall
            doors.append([r0 * TOY_S, c0 * TOY_S + TOY_S / 2, (r1 + 1) * TOY_S, c0 * TOY_S + TOY_S / 2])
        else:
            doors.append([r0 * TOY_S + TOY_S / 2, c0 * TOY_S, r0 * TOY_S + TOY_S / 2, (c1 + 1) * TOY_S])
        door_cells |= big(txt == name)
    gt, _ = ndimage.label(~obstacle & ~door_cells)
    return obstacle, np.array(doors, np.float32), gt.astype(np.int32)


@chex.dataclass
class ToyState:
    pose: chex.Array   # float32[B, 3]
    seen: chex.Array   # bool[B, H, W]
    hit: chex.Array    # bool[B, H, W]


def observe(obstacle, seen, hit, pose, fov):
    h, w = obstacle.shape
    ang = pose[2] + jnp.linspace(-fov / 2, fov / 2, RAYS)
    t = jnp.arange(0.0, RANGE, STEP)
    pr = pose[0] + t[None, :] * jnp.sin(ang)[:, None]
    pc = pose[1] + t[None, :] * jnp.cos(ang)[:, None]
    r, c = jnp.floor(pr).astype(jnp.int32), jnp.floor(pc).astype(jnp.int32)
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    occ = jnp.where(inside, obstacle[jnp.clip(r, 0, h - 1), jnp.clip(c, 0, w - 1)], True)
    before = jnp.cumsum(occ, axis=1) - occ  # obstacles strictly before each sample
    vis = inside & (before == 0)
    rr, cc = jnp.where(vis, r, h), jnp.where(vis, c, w)
    seen = seen.at[rr, cc].set(True, mode="drop")
    hit = hit.at[rr, cc].set(occ & vis, mode="drop") | hit
    return seen, hit


class ToyEnv(EnvAdapterBase):
    """EnvAdapter over true obstacle maps (scenes = bool[B, H, W])."""

    def select(self, scenes, indices, shape=None):
        sel = np.asarray(scenes)[list(indices)]
        if shape is not None:   # padding is wall, as beyond the grid's edge
            pad = np.ones((sel.shape[0],) + tuple(max(a, b) for a, b in zip(shape, sel.shape[1:])), bool)
            pad[:, :sel.shape[1], :sel.shape[2]] = sel
            sel = pad
        return jnp.asarray(sel)

    def reset(self, key, scenes, starts):
        b, h, w = scenes.shape
        z = jnp.zeros((b, h, w), bool)
        return ToyState(pose=jnp.asarray(starts), seen=z, hit=z)

    def step(self, scenes, state, actions):
        return jax.vmap(self._step1)(scenes, state.pose, state.seen, state.hit, actions), {}

    @staticmethod
    def _step1(obs, pose, seen, hit, a):
        dh = jnp.where(a == nv.TURN_LEFT, -np.pi / 6, jnp.where(a == nv.TURN_RIGHT, np.pi / 6, 0.0))
        head = pose[2] + dh
        dist = jnp.where(a == nv.FORWARD, 5.0, 0.0)
        rc = pose[:2] + dist * jnp.stack([jnp.sin(head), jnp.cos(head)])
        rr = jnp.arange(obs.shape[0])[:, None] + 0.5
        cc = jnp.arange(obs.shape[1])[None, :] + 0.5
        ok = ~jnp.any(obs & ((rr - rc[0]) ** 2 + (cc - rc[1]) ** 2 <= 9.0))
        rc = jnp.where(ok, rc, pose[:2])
        pose = jnp.concatenate([rc, head[None]])
        seen, hit = observe(obs, seen, hit, pose, np.pi / 2)
        return ToyState(pose=pose, seen=seen, hit=hit)

    def pose(self, state):
        return state.pose

    def maps(self, state):
        return dict(free=state.seen & ~state.hit, obstacle=state.hit, explored=state.seen | state.hit,
                    wall=state.hit)


def toy_wavefront(free, blocked, unknown, seed):
    """Test stand-in for the wavefront kernel: 8-connected flood fill from the seed, frontier around it."""
    h, w = free.shape
    ok = free & ~blocked
    reg0 = jnp.zeros((h, w), bool).at[seed[0], seed[1]].set(True) & ok

    def grow(r):
        d = jax.lax.reduce_window(r, False, jax.lax.bitwise_or, (3, 3), (1, 1), "SAME")
        return d & ok

    reg = jax.lax.while_loop(lambda c: c[1], lambda c: (grow(c[0]), jnp.any(grow(c[0]) != c[0])),
                             (reg0, jnp.bool_(True)))[0]
    near = jax.lax.reduce_window(reg, False, jax.lax.bitwise_or, (3, 3), (1, 1), "SAME")
    return reg, near & unknown & ~reg


def toy_kernels():
    """The project kernels where they exist, else the test stand-ins."""
    k = {}
    try:
        from roomseg_jax.kernels import bounded_wavefront
        k["wavefront"] = bounded_wavefront
    except (ImportError, AttributeError):
        k["wavefront"] = toy_wavefront
    try:
        from roomseg_jax.kernels import geodesic_distance, short_term_goal, steer_action
        k.update(distance=geodesic_distance, stg=short_term_goal, steer=steer_action)
    except (ImportError, AttributeError):
        k.update(distance=bfs_distance, stg=stg, steer=steer)
    return k


STARTS = [[12.0, 12.0, 0.0], [50.0, 100.0, 3.0], [20.0, 50.0, 1.5]]


def make_runner(out, starts=STARTS, budget=400, sealed=(), **config):
    """A ``BatchRunner`` on the toy world with ground-truth doors; ``config``: ``runner.*`` keys.
    ``sealed``: the episodes that start in the toy with every door walled up (one room: done early)."""
    obstacle, doors, gt = toy_plan()
    closed = obstacle | (gt == 0)  # door cells are the free cells of no room
    info = SceneInfo(passable=~obstacle, gt=gt, doors=doors, frame=MapFrame(*obstacle.shape), crop=obstacle.shape,
                     name="toy")
    info_closed = dataclasses.replace(info, passable=~closed, doors=np.zeros((0, 4), np.float32), name="sealed")
    specs = [EpisodeSpec(k=i, scene=int(i in sealed), start=np.array(s, np.float32)) for i, s in enumerate(starts)]
    # the toy's obstacle map is exact (no depth spill): no label growth into walls
    runner = dict(door_source="gt", step_budget=budget, rollout_cap=60, label_grow_cells=0)
    cfg = Config().replace({f"runner.{k}": v for k, v in dict(runner, **config).items()})
    return BatchRunner(ToyEnv(), np.stack([obstacle, closed]), [info, info_closed], specs, cfg, out,
                       kernels=toy_kernels())
