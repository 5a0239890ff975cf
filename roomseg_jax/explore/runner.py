"""Batch runner: B episodes (any mix of scenes and starts) explore together until each is done.

The loop (paper Sec. III; ARCHITECTURE "data flow of one step"):

1. device: one navigation rollout (``navigate.make_rollout``) for the whole batch: each agent drives
   to its goal, then scans 360 degrees (12 right turns, inside the same loop), then waits; the
   rollout returns as soon as ``wake_fraction`` of the live agents wait (or after ``rollout_cap``
   steps), so agents rarely idle while others finish;
2. host, for the episodes that just finished a scan only: one map transfer; doors from the scan
   (``door_source="detector"``, the default and the paper's method: one detector call for all views
   of all those episodes, Eq. 2 and the ray-gap candidates batched (``explore.door_evidence``), then
   ``explore.doors`` per episode; ``"rays"``: the same with stage 1 only; ``"gt"``: an oracle for
   tests, the boundaries between ground-truth rooms once the agent has seen them); the selector's walls;
3. device: the bounded wavefront and the geodesic distance from each of those robots, batched;
4. host: each of those episodes' selector (``RoomPolicy`` by default) updates its topology map and
   returns its goal; episodes that are done or out of steps are finished and written at once.

Batch compaction (``RunnerConfig.compact``): under vmap a finished agent is still rendered and
mapped every step, so once at most half the device batch is still running, the runner gathers the
running episodes' slots (environment state, navigation state, scenes) into a batch of the next
power of two (at least ``compact_min``), padded with held-still copies, and remaps each episode's
slot. An agent's step does not depend on its slot or the batch size, so the results are the same.

Steps: every environment action of an agent counts (moves and the 12 turns of a scan); an episode
ends when its selector says done ("all rooms explored"), at its step budget ("step budget"), or
after ``max_idle`` goals in a row without moving ("stuck"). Budget default: ``steps_per_m2`` x
the scene's free area (1000 steps for ~50 m2), at least ``min_budget``.

Results are written as each episode ends (``outputs.write_episode``: temp folder, then rename; the
built map's free space goes with them as ``map_free.npy``, in the labels' frame);
episodes whose outputs exist are skipped, so a killed run resumes without losing or repeating any.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Protocol, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from scipy import ndimage

from roomseg_jax.explore import frontiers as fr
from roomseg_jax.explore import navigate as nv
from roomseg_jax.explore import outputs as out_io
from roomseg_jax.explore.policy import Goal, GoalKind, RoomPolicy, ScanContext
from roomseg_jax.explore.topology import Door

CELL_M = 0.05
_COMPILED: dict = {}   # (env key, planner setup) -> (jitted rollout, jitted maps)
# "none": no doors at all (the frontier baselines WFD / FFD, which do not look for rooms)
DOOR_SOURCES = ("detector", "rays", "gt", "none")


@dataclasses.dataclass(frozen=True)
class RunnerConfig:
    door_source: str = "detector"      # "detector" (the paper) | "rays" | "gt" (oracle, for tests) | "none"
    max_steps: int | None = None       # per-episode step budget; None: scaled to the free area
    steps_per_m2: float = 20.0         # 1000 steps for a ~50 m2 home
    min_budget: int = 300
    frontier_goal_steps: int = 20      # steps per frontier goal (the authors' 20)
    rollout_cap: int = 40              # steps one rollout may run before the host looks again
    wake_fraction: float = 0.25        # a rollout ends once this share of the live agents waits for the host
    scan_steps: int = 12               # a 360-degree scan = 12 turns of 30 deg
    max_idle: int = 8                  # goals in a row without a move -> "stuck"
    label_grow_cells: int = 1          # final labels take this ring of obstacle cells (depth points spill ~1 cell)
    gt_door_range_cells: float = 70.0  # gt doors: seen once their middle is explored and this near
    compact: bool = True               # shrink the device batch as its episodes end (same results, less waste)
    # never below this many slots: each new batch size compiles the rollout once (~8 s on 2 CPU cores);
    # in the runner benchmark (B=16) 16 -> 8 saves about that much per batch, 8 -> 4 only a quarter of it
    compact_min: int = 8
    nav: nv.NavParams = nv.NavParams()
    frontier: fr.FrontierParams = fr.FrontierParams()

    def __post_init__(self):
        if self.door_source not in DOOR_SOURCES:
            raise ValueError(f"door_source must be one of {DOOR_SOURCES}, got {self.door_source!r}")
        if self.max_steps is not None and self.max_steps <= 0:
            raise ValueError(f"max_steps (step budget) must be positive, got {self.max_steps}")
        if self.compact_min < 1:
            raise ValueError(f"compact_min must be at least 1, got {self.compact_min}")


@dataclasses.dataclass
class SceneInfo:
    """Host facts of one scene the runner needs (not the agent's knowledge)."""

    passable: np.ndarray      # bool[H, W] cells the robot may stand on
    gt: np.ndarray | None     # int32[H', W'] ground-truth room ids to score against (None: no scores)
    doors: np.ndarray         # float32[D, 4] open doors (r0, c0, r1, c1), cells
    frame: out_io.MapFrame    # map_server frame of the output labels
    crop: tuple[int, int]     # (rows, cols) of the input map inside the (padded) grid
    name: str = ""
    fill: str = "free"        # outputs.final_labels fill: "rooms" where the GT counts furniture as room


@dataclasses.dataclass
class EpisodeSpec:
    k: int                 # episode id (its output folder is episode_<k>)
    scene: int             # index into the scene list
    start: np.ndarray      # float32[3] (row, col, heading) cells / radians


class EnvAdapter(Protocol):
    """What the runner needs from an environment (``SimEnv`` wraps ``roomseg_jax.sim.env``).

    Optional, for batch compaction: ``take(state, idx int[B']) -> state`` of those slots (default:
    every leaf indexed on its leading axis); ``batch_invariant`` (default True): an agent's step does
    not depend on its slot or the batch size (False, e.g., with noise drawn per batch position,
    turns compaction off)."""

    def select(self, scenes, indices: Sequence[int]) -> Any: ...  # the batch of scenes, one per slot
    def reset(self, key, scenes, starts) -> Any: ...
    def step(self, scenes, state, actions) -> tuple[Any, dict]: ...  # jittable; (state, {"rgb", "depth"} or {})
    def pose(self, state): ...                                  # float32[B, 3], jittable
    def maps(self, state) -> dict: ...                          # free/obstacle/explored/wall bool[B, H, W], jittable


@dataclasses.dataclass
class _Episode:
    spec: EpisodeSpec
    slot: int
    budget: int
    selector: Any
    steps: int = 0
    idle: int = 0
    done: bool = False
    goal: Goal | None = None
    trajectory: list = dataclasses.field(default_factory=list)
    coverage: list = dataclasses.field(default_factory=list)   # (steps, ratio, area m2)
    gt_known: set = dataclasses.field(default_factory=set)   # gt door indices the topology kept
    pending: list = dataclasses.field(default_factory=list)  # gt door indices offered this scan
    known_doors: list = dataclasses.field(default_factory=list)  # explore.doors.Door the topology kept
    offered: list = dataclasses.field(default_factory=list)      # explore.doors.Door offered this scan
    explorable: np.ndarray | None = None


def step_budget(passable: np.ndarray, config: RunnerConfig) -> int:
    if config.max_steps is not None:
        return int(config.max_steps)
    area = float(passable.sum()) * CELL_M * CELL_M
    return max(config.min_budget, int(round(config.steps_per_m2 * area)))


def compact_size(n_live: int, batch: int, minimum: int) -> int:
    """Device batch for ``n_live`` running episodes in a batch of ``batch`` slots: the next power of
    two (at least ``minimum``) when that at least halves the batch, else ``batch`` (each new size
    costs one compile of the rollout, so only big steps pay off)."""
    nb = max(minimum, 1 << (n_live - 1).bit_length())
    return nb if 2 * nb <= batch else batch


def batch_sizes(batch: int, config: RunnerConfig) -> list[int]:
    """Every device batch size a run that starts with ``batch`` episodes may use, largest first."""
    sizes, todo = {batch}, [batch]
    while config.compact and todo:
        b = todo.pop()
        for nb in {compact_size(n, b, config.compact_min) for n in range(1, b + 1)} - sizes:
            sizes.add(nb)
            todo.append(nb)
    return sorted(sizes, reverse=True)


def gt_separators(room: np.ndarray, min_cells: int = 4) -> np.ndarray:
    """float32[D, 4] (r0, c0, r1, c1): every stretch of boundary between two ground-truth rooms.

    The "gt" door source: door openings and open-plan cuts alike (a scene's door list misses the
    latter, which its ground truth still splits). Each 8-connected run of cells of room a that touch
    room b (4-neighbours) gives one segment along its principal axis, extended by a cell each way so
    that the virtual wall meets the walls.
    """
    room = np.asarray(room)
    out = []
    pairs: dict = {}
    for axis in (0, 1):
        a = room if axis == 0 else room.T
        u, v = a[:-1], a[1:]
        touch = (u > 0) & (v > 0) & (u != v)
        for i, j in np.argwhere(touch):
            key = (min(u[i, j], v[i, j]), max(u[i, j], v[i, j]))
            # the boundary point between the two cell centres, back in (row, col)
            p = (i + 1.0, j + 0.5) if axis == 0 else (j + 0.5, i + 1.0)
            pairs.setdefault(key, []).append(p)
    for key in sorted(pairs):
        pts = np.asarray(pairs[key])
        mask = np.zeros(room.shape, bool)
        cells = np.floor(pts).astype(int).clip(0, np.array(room.shape) - 1)
        mask[cells[:, 0], cells[:, 1]] = True
        lab, n = ndimage.label(ndimage.binary_dilation(mask, np.ones((3, 3), bool)), np.ones((3, 3), bool))
        comp = lab[cells[:, 0], cells[:, 1]]
        for k in range(1, n + 1):
            q = pts[comp == k]
            if len(q) < min_cells:
                continue
            mid = q.mean(0)
            _, _, vt = np.linalg.svd(q - mid, full_matrices=False)
            t = (q - mid) @ vt[0]
            e0, e1 = mid + (t.min() - 1.0) * vt[0], mid + (t.max() + 1.0) * vt[0]
            out.append([e0[0], e0[1], e1[0], e1[1]])
    return np.asarray(out, np.float32).reshape(-1, 4)


def gt_doors_seen(doors: np.ndarray, free: np.ndarray, explored: np.ndarray, robot_rc: np.ndarray,
                  range_cells: float, skip: set) -> list[tuple[int, Door]]:
    """Ground-truth doors the agent has seen: middle explored and within range; waypoints on free cells.

    Waypoints as the authors place them: mid +- 0.85 x width along the normal, shrunk by 0.9 until
    the cell is seen free (at most 12 tries); a door without two such cells is not reported yet.
    """
    out = []
    h, w = free.shape
    for i, (r0, c0, r1, c1) in enumerate(doors):
        if i in skip:
            continue
        p, q = np.array([r0, c0], float), np.array([r1, c1], float)
        mid = (p + q) / 2
        mr, mc = int(mid[0]), int(mid[1])
        if not (0 <= mr < h and 0 <= mc < w) or not explored[mr, mc]:
            continue
        if np.linalg.norm(mid - robot_rc) > range_cells:
            continue
        along = (q - p) / max(np.linalg.norm(q - p), 1e-6)
        normal = np.array([-along[1], along[0]])
        off = float(np.clip(0.85 * np.linalg.norm(q - p), 8.0, 16.0))
        wps = []
        for sgn in (1.0, -1.0):
            d, wp = off, None
            for _ in range(12):
                cand = mid + sgn * d * normal
                rr, cc = int(cand[0]), int(cand[1])
                if 0 <= rr < h and 0 <= cc < w and free[rr, cc]:
                    wp = cand
                    break
                d *= 0.9
            wps.append(wp)
        if wps[0] is not None and wps[1] is not None:
            out.append((i, Door(ends=np.stack([p, q]), waypoints=np.stack(wps))))
    return out


def clear_collision_marks(goal: Goal | None, reached: bool, goal_moves: int) -> bool:
    """Whether an agent's collision marks are forgotten before its next goal: after a goal that got
    no move at all (the marks may have boxed it in), or a missed route to a room (next room or
    escape: the marks may have sealed a doorway; measured on a held-out office, a missed way back
    into a room made the policy give that room up at 17 % coverage)."""
    if goal is None or reached:
        return False
    return goal_moves == 0 or goal.kind in (GoalKind.NEXT_ROOM, GoalKind.ESCAPE)


def explorable_from(passable: np.ndarray, start_rc: np.ndarray) -> np.ndarray:
    """bool[H, W]: passable cells 8-connected to the start (coverage denominator)."""
    lab, _ = ndimage.label(passable, structure=np.ones((3, 3), bool))
    r, c = int(start_rc[0]), int(start_rc[1])
    return lab == lab[r, c] if lab[r, c] > 0 else passable


class BatchRunner:
    """Runs a list of episodes on one stacked scene batch (``env`` + ``scenes`` padded alike)."""

    def __init__(self, env: EnvAdapter, scenes: Any, infos: Sequence[SceneInfo], specs: Sequence[EpisodeSpec],
                 config: RunnerConfig, out_dir, *, scene_of_slot: Sequence[int] | None = None,
                 selector_factory: Callable | None = None, detector: Any = None, seed: int = 0,
                 kernels: dict | None = None):
        self.env, self.scenes, self.infos, self.config = env, scenes, list(infos), config
        self.out = out_dir
        self.specs = list(specs)
        self.seed = seed
        self.selector_factory = selector_factory or (
            lambda spec, shape: RoomPolicy(spec.start[:2], shape, config.frontier))
        self.detector = detector
        self.timers = dict(rollout=0.0, wavefront=0.0, detector=0.0, host=0.0, write=0.0)
        # slot_steps: rollout steps x device batch (agent_steps of it did work; the rest is waste)
        self.counts = dict(agent_steps=0, slot_steps=0, scans=0, rollouts=0, compactions=0)
        # kernels: {"wavefront", "distance", "stg", "steer"} overrides (tests); default roomseg_jax.kernels
        self.kernels = dict(kernels or {})
        k = self.kernels
        ck = (getattr(env, "cache_key", id(env)), config.nav, config.rollout_cap, tuple(sorted(k.items())))
        if ck not in _COMPILED:  # one compile per environment / planner setup, shared by every runner
            _COMPILED[ck] = (nv.make_rollout(lambda sc, st, a: env.step(sc, st, a), env.pose,
                                             lambda st: env.maps(st)["obstacle"], config.nav, config.rollout_cap,
                                             distance_fn=k.get("distance"), stg_fn=k.get("stg"),
                                             steer_fn=k.get("steer"), scan_turns=config.scan_steps,
                                             view_shape=getattr(env, "view_shape", None)),
                             jax.jit(env.maps))
        self._rollout, self._maps = _COMPILED[ck]
        self._compacting = config.compact and getattr(env, "batch_invariant", True)

    # ------------------------------------------------------------------ host helpers
    def _gt_doors(self, ep: _Episode, m: dict, robot_rc) -> list[Door]:
        info = self.infos[ep.spec.scene]
        found = gt_doors_seen(info.doors, m["free"], m["explored"], robot_rc,
                              self.config.gt_door_range_cells, ep.gt_known)
        ep.pending = [i for i, _ in found]
        return [d for _, d in found]

    def _scan_doors(self, live, m_all, poses, views) -> dict:
        """Doors of every live episode's scan: one detector call and one Eq. 2 / ray call for all."""
        from roomseg_jax.explore import door_evidence, doors
        slots = np.array([e.slot for e in live])
        det = self.detector if self.config.door_source == "detector" else None
        if det is None and self.config.door_source == "detector":
            import detector as det_pkg
            det = self.detector = det_pkg.load()
        if "rgb" not in views:
            raise ValueError(f"door_source={self.config.door_source!r} needs the scan views: the environment "
                             "adapter must set view_shape and return rgb / depth from step")
        ev = door_evidence.scan_evidence(det, np.asarray(views["rgb"])[slots], np.asarray(views["depth"])[slots],
                                         np.asarray(views["view_pose"])[slots], m_all["free"][slots],
                                         poses[slots, :2].astype(np.float32))
        mode = "fused" if det is not None else "rays"
        out = {}
        for e, evi in zip(live, ev):
            s = e.slot
            found = doors.extract_doors(wall=m_all["wall"][s], obstacle=m_all["obstacle"][s], free=m_all["free"][s],
                                        robot_rc=poses[s, :2], ray_points=evi.ray_points, ray_valid=evi.ray_valid,
                                        vision_score=evi.vision_score, mode=mode, known=tuple(e.known_doors))
            e.offered = found
            out[s] = [Door(ends=np.stack([d.p, d.q]).astype(np.float64), waypoints=np.asarray(d.waypoints, np.float64))
                      for d in found]
        return out

    def _finish(self, ep: _Episode, m: dict, reason: str, t0: float) -> dict:
        t = time.perf_counter()
        info = self.infos[ep.spec.scene]
        rows, cols = info.crop
        topo = ep.selector.topo if hasattr(ep.selector, "topo") else None
        if topo is not None:
            labels = out_io.final_labels(topo, m["free"], m["wall"], m["explored"], info.fill,
                                         grow_cells=self.config.label_grow_cells)
        else:
            labels = ep.selector.labels(m)
        labels = labels[:rows, :cols]
        metrics = dict(episode=ep.spec.k, scene=info.name, start=[float(x) for x in ep.spec.start],
                       steps=ep.steps, termination=reason, wall_s=time.perf_counter() - t0,
                       n_rooms_found=int(len(np.unique(labels[labels > 0]))))
        expl = ep.explorable
        cov = float((m["explored"] & expl).sum()) / max(int(expl.sum()), 1)
        metrics.update(coverage_ratio=cov, coverage_m2=float((m["explored"] & expl).sum()) * CELL_M ** 2)
        if info.gt is not None:
            from roomseg_jax.metrics import segmentation_scores
            s = segmentation_scores(labels, info.gt)
            metrics.update({k: float(s[k]) for k in ("precision", "recall", "precision_area", "recall_area")},
                           n_gt_rooms=int(s["n_rooms"]), n_segments=int(s["n_segments"]))
        files = {"metrics.json": metrics,
                 "trajectory.json": dict(rc=np.asarray(ep.trajectory, np.float32).round(2).tolist()),
                 "coverage.json": dict(steps=[c[0] for c in ep.coverage], ratio=[c[1] for c in ep.coverage],
                                       area_m2=[c[2] for c in ep.coverage])}
        if topo is not None:
            files["topology.json"] = topo.to_json(info.frame.to_xy)
            files["rooms.json"] = out_io.rooms_json(labels, topo, info.frame)
            try:
                from roomseg_jax import viz
                files["overlay.png"] = viz.overlay(labels, m["free"][:rows, :cols], m["obstacle"][:rows, :cols],
                                                   topo, np.asarray(ep.trajectory))
            except Exception as e:  # a picture must never lose an episode's results
                metrics["overlay_error"] = repr(e)
        out_io.write_episode(self.out, ep.spec.k, files, labels, info.frame, map_free=m["free"][:rows, :cols])
        self.timers["write"] += time.perf_counter() - t
        ep.done = True
        return metrics

    def _coverage(self, ep: _Episode, explored: np.ndarray) -> None:
        seen = int((explored & ep.explorable).sum())
        ep.coverage.append((ep.steps, seen / max(int(ep.explorable.sum()), 1), seen * CELL_M ** 2))

    # ------------------------------------------------------------------ main loop
    def _take(self, live: list[_Episode], nb: int, state, nav, scenes):
        """(state, nav, scenes) of a batch of ``nb`` slots: the ``live`` episodes' slots first (each
        episode's ``slot`` is remapped), then padding copies of the first, not live, so that they
        hold still and count no steps."""
        idx = np.array([e.slot for e in live] + [live[0].slot] * (nb - len(live)))
        take = getattr(self.env, "take", lambda st, i: jax.tree.map(lambda x: x[i], st))
        nav = jax.tree.map(lambda x: x[idx], nav)
        pad = jnp.asarray(np.arange(nb) >= len(live))
        nav = nav.replace(live=nav.live & ~pad, active=nav.active & ~pad, waiting=nav.waiting & ~pad,
                          scan_left=jnp.where(pad, 0, nav.scan_left))
        for j, e in enumerate(live):
            e.slot = j
        return take(state, idx), nav, jax.tree.map(lambda x: x[idx], scenes)

    def precompile(self) -> float:
        """Compiles ahead what a run otherwise compiles the first time it needs it (warm-ups): the
        wavefront and distance at every ready-batch size (powers of two up to B) and, with compaction,
        the rollout, maps and goal set-up at every smaller batch size; returns the seconds spent."""
        t = time.perf_counter()
        todo = self._todo()
        if not todo:
            return 0.0
        eps, state, nav, scenes = self._start(todo)
        _, h, w = nav.collision.shape
        for nb in (1 << i for i in range((len(eps) - 1).bit_length() + 1)):
            one = np.zeros((nb, h, w), bool)
            one[:, 0, 0] = True
            seeds = np.zeros((nb, 2), np.int32)
            region, frontier = fr.room_regions(one, ~one, ~one, seeds, self.kernels.get("wavefront"))
            fr.robot_distances(region | frontier, seeds, self.kernels.get("distance"))
        if not self._compacting:
            return time.perf_counter() - t
        nav = nav.replace(live=jnp.zeros_like(nav.live))  # nobody moves: each rollout returns at once
        for nb in batch_sizes(len(eps), self.config)[1:]:
            st, na, sc = self._take(eps[:1], nb, state, nav, scenes)
            jax.block_until_ready(self._rollout(st, na, sc, np.int32(1)))
            jax.block_until_ready(self._maps(st))
            no = np.zeros(nb, bool)
            jax.block_until_ready(self._navigate_setup(na, [], None, no, no))
        return time.perf_counter() - t

    def _start(self, todo: list[EpisodeSpec]):
        """(episodes, env state, nav state, scenes) of a fresh batch, one slot per episode."""
        # scenes are padded at the bottom / right to the batch's largest grid (sim.scene.stack_scenes)
        used = {s.scene for s in todo}
        shape = tuple(max(self.infos[i].passable.shape[d] for i in used) for d in (0, 1))
        eps = []
        for slot, spec in enumerate(todo):
            info = self.infos[spec.scene]
            ep = _Episode(spec=spec, slot=slot, budget=step_budget(info.passable, self.config),
                          selector=self.selector_factory(spec, shape))
            passable = np.zeros(shape, bool)
            passable[:info.passable.shape[0], :info.passable.shape[1]] = info.passable
            ep.explorable = explorable_from(passable, spec.start[:2])
            ep.trajectory.append(spec.start[:2].tolist())
            eps.append(ep)
        scenes = self.env.select(self.scenes, [e.spec.scene for e in eps])
        state = self.env.reset(jax.random.PRNGKey(self.seed), scenes,
                               np.stack([e.spec.start for e in eps]).astype(np.float32))
        nav = nv.init_nav(len(eps), shape, self.config.scan_steps, getattr(self.env, "view_shape", None))
        return eps, state, nav, scenes

    def _todo(self) -> list[EpisodeSpec]:
        """The episodes not yet written (a killed run resumes with the rest)."""
        return [s for s in self.specs if not out_io.episode_done(self.out, s.k)]

    def run(self, progress: Callable[[int], None] | None = None) -> list[dict]:
        todo = self._todo()
        if not todo:
            return []
        eps, state, nav, scenes = self._start(todo)
        b = len(eps)
        t0 = time.perf_counter()
        results = []
        while any(not e.done for e in eps):
            live = [e for e in eps if not e.done]
            t = time.perf_counter()
            nb = compact_size(len(live), b, self.config.compact_min) if self._compacting else b
            if nb < b:
                state, nav, scenes = self._take(live, nb, state, nav, scenes)
                b = nb
                self.counts["compactions"] += 1
            min_wait = max(1, int(math.ceil(self.config.wake_fraction * len(live))))
            state, nav, trace = self._rollout(state, nav, scenes, np.int32(min_wait))
            n = int(trace["n_steps"])
            self.timers["rollout"] += time.perf_counter() - t
            self.counts["rollouts"] += 1
            self.counts["slot_steps"] += n * b
            t = time.perf_counter()
            moves, waiting = np.asarray(nav.moves), np.asarray(nav.waiting)
            reached, goal_moves = np.asarray(nav.reached), np.asarray(nav.goal_moves)
            scanned = np.asarray(nav.scanned)
            acts, tp = np.asarray(trace["actions"])[:n], np.asarray(trace["poses"])[:n]
            for e in live:
                e.steps += int(moves[e.slot])
                self.counts["agent_steps"] += int(moves[e.slot])
                fwd = acts[:, e.slot] == nv.FORWARD
                e.trajectory.extend(tp[fwd, e.slot, :2].round(2).tolist())
            ready = [e for e in live if waiting[e.slot]]  # just finished a scan: host work for these only
            if not ready:
                self.timers["host"] += time.perf_counter() - t
                continue
            self.counts["scans"] += int(scanned[[e.slot for e in ready]].sum())
            for e in ready:
                if e.goal is not None:
                    e.idle = e.idle + 1 if (goal_moves[e.slot] == 0 and not reached[e.slot]) else 0
                    if hasattr(e.selector, "report"):
                        e.selector.report(e.goal, bool(reached[e.slot]))
            m_all = {k: np.asarray(v) for k, v in self._maps(state).items()}
            poses = np.asarray(self.env.pose(state))
            goals = self._decide(ready, m_all, poses, trace, scanned)
            finished = np.zeros(b, bool)
            clear = np.zeros(b, bool)
            for e in ready:
                clear[e.slot] = clear_collision_marks(e.goal, bool(reached[e.slot]), int(goal_moves[e.slot]))
            for e in ready:
                m = {k: v[e.slot] for k, v in m_all.items()}
                self._coverage(e, m["explored"])
                g = goals[e.slot]
                reason = None
                if g.kind == GoalKind.DONE:
                    reason = "all rooms explored"
                elif e.steps >= e.budget:
                    reason = "step budget"
                elif e.idle >= self.config.max_idle:
                    reason = "stuck"
                if reason:
                    results.append(self._finish(e, m, reason, t0))
                    finished[e.slot] = True
                    if progress:
                        progress(1)
                else:
                    e.goal = g
            nav = self._navigate_setup(nav, ready, poses, finished, clear)
            self.timers["host"] += time.perf_counter() - t
        self.wall_s = time.perf_counter() - t0
        return results

    def _decide(self, ready, m_all, poses, trace, scanned) -> dict:
        """Doors, batched wavefront + distance, then the goal of every episode that just scanned.

        ``scanned`` bool[B]: whether the slot's wait follows a scan; one that skipped it (its goal
        ended without a move, ``navigate``) has no new views, hence no new doors, this time.
        The device calls take the ready episodes padded to a power of two (few compiled shapes)."""
        _, h, w = m_all["free"].shape
        cfg = self.config.frontier
        nb = 1 << (len(ready) - 1).bit_length()
        ctxs, walls = {}, {}
        free_in = np.zeros((nb, h, w), bool)
        blocked = np.ones((nb, h, w), bool)
        unknown = np.zeros((nb, h, w), bool)
        seeds = np.zeros((nb, 2), np.int32)
        t = time.perf_counter()
        if self.config.door_source == "gt":
            door_lists = {e.slot: self._gt_doors(e, {k: v[e.slot] for k, v in m_all.items()}, poses[e.slot, :2])
                          for e in ready}
        elif self.config.door_source == "none":
            door_lists = {e.slot: [] for e in ready}
        else:
            looked = [e for e in ready if scanned[e.slot]]
            door_lists = self._scan_doors(looked, m_all, poses, trace) if looked else {}
            for e in ready:
                if not scanned[e.slot]:
                    e.offered, door_lists[e.slot] = [], []
        self.timers["detector"] += time.perf_counter() - t
        for j, e in enumerate(ready):
            s = e.slot
            ctx = ScanContext(free=m_all["free"][s], obstacle=m_all["obstacle"][s], explored=m_all["explored"][s],
                              robot_rc=poses[s, :2].astype(np.float64), new_doors=door_lists[s], step=e.steps)
            ctxs[j] = ctx
            walls[j] = e.selector.walls(ctx)
            free_in[j], blocked[j], unknown[j] = fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored,
                                                                     walls[j], cfg.inflate_cells)
            seeds[j] = fr.wave_seed(free_in[j], poses[s, :2])
            free_in[j, seeds[j, 0], seeds[j, 1]] = True  # the wave starts there even when boxed in
        t = time.perf_counter()
        wave, distf = self.kernels.get("wavefront"), self.kernels.get("distance")
        region, frontier = fr.room_regions(free_in, blocked, unknown, seeds, wave)
        dist = fr.robot_distances(region | frontier, seeds, distf)
        self.timers["wavefront"] += time.perf_counter() - t
        goals = {}
        for j, e in enumerate(ready):

            def recompute(new_walls, seed_rc=None, j=j):
                """(region, frontier) of this episode's map with ``new_walls``, from the robot or from
                the cell ``seed_rc`` (a batch of one, not the whole padded batch again)."""
                fi, bl, un = fr.wavefront_inputs(ctxs[j].free, ctxs[j].obstacle, ctxs[j].explored,
                                                 new_walls, cfg.inflate_cells)
                seed = seeds[j] if seed_rc is None else fr.wave_seed(fi, np.asarray(seed_rc, np.float64))
                fi[seed[0], seed[1]] = True
                r, f = fr.room_regions(fi[None], bl[None], un[None], seed[None], wave)
                return r[0], f[0]

            goals[e.slot] = e.selector.select(ctxs[j], region[j], frontier[j], dist[j], recompute)
            # doors the topology kept are not offered again; those it rejected may be, from a later scan
            if self.config.door_source == "gt":
                kept = getattr(e.selector, "last_kept", range(len(e.pending)))
                e.gt_known.update(e.pending[i] for i in kept)
            elif self.config.door_source in ("detector", "rays"):
                kept = getattr(e.selector, "last_kept", range(len(e.offered)))
                e.known_doors += [e.offered[i] for i in kept]
        return goals

    def _navigate_setup(self, nav, ready, poses, finished, clear):
        b = finished.shape[0]
        which = np.zeros(b, bool)
        goals = np.zeros((b, 2), np.float32)
        budgets = np.zeros(b, np.int32)
        radius = np.zeros(b, np.float32)
        avoid = np.zeros((b,) + tuple(nav.avoid.shape[1:]), bool)
        for e in ready:
            s = e.slot
            which[s] = True
            if e.done:
                continue
            goals[s] = e.goal.target_rc
            if e.goal.kind == GoalKind.FRONTIER:
                n = self.config.frontier_goal_steps
                radius[s] = self.config.nav.success_radius_cells
                topo = getattr(e.selector, "topo", None)
                if topo is not None:  # the goal is in the room: the path must not leave it through a door
                    avoid[s] = topo.door_walls(avoid.shape[1:], self.config.frontier.door_thickness)
            else:  # a route through doors: enough steps for its length, turns included
                radius[s] = self.config.nav.waypoint_radius_cells
                pts = [poses[s, :2]] + list(e.goal.waypoints or [e.goal.target_rc])
                length = sum(float(np.linalg.norm(np.asarray(a) - np.asarray(c))) for a, c in zip(pts, pts[1:]))
                n = self.config.frontier_goal_steps + int(math.ceil(1.5 * length / self.config.nav.forward_cells))
            # leave room for the scan that follows, so that an episode ends near its budget
            budgets[s] = max(1, min(n, e.budget - e.steps - self.config.scan_steps))
        return nv.set_goals(nav, which, goals, budgets, radius, finished, clear, avoid)

    def time_split(self) -> dict:
        """Seconds per phase: rollout (device: render + map + plan, scans included), wavefront (device),
        detector (door extraction incl. the detector), write (outputs), host (the rest of the host work)."""
        t = dict(self.timers)
        t["host"] = t["host"] - t["wavefront"] - t["detector"] - t["write"]  # host timer encloses those
        t.pop("scan", None)
        return dict(timers={k: round(v, 3) for k, v in t.items()}, counts=dict(self.counts),
                    wall_s=round(getattr(self, "wall_s", 0.0), 3))
