"""Batch runner: B episodes (any mix of scenes and starts) explore together until each is done.

One round of the loop (paper Sec. III; ``docs/ARCHITECTURE.md``, "one scan round"):

1. device: one navigation rollout (``navigate.make_rollout``) for the whole batch: each agent drives
   to its goal, then scans 360 degrees (inside the same loop), then waits; the rollout returns as
   soon as ``wake_fraction`` of the live agents wait (or after ``rollout_cap`` steps);
2. host, for the episodes that just finished a scan only: one map transfer, then their doors from
   the door source (``door_sources``: one detector call for all their views);
3. device: the bounded wavefront and the geodesic distance from each of those robots, batched;
4. host: each of those episodes' selector (``policy.RoomPolicy`` by default) updates its topology
   map and returns its goal (``types.GoalSelector``); episodes that are done or out of steps are
   finished and written at once (``episode.finish``), the others get navigation orders.

As episodes end the running ones move into a smaller device batch (``slots``); episodes whose
outputs exist are skipped, so a killed run resumes without losing or repeating any.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax import compile_cache
from roomseg_jax.explore import frontiers as fr
from roomseg_jax.explore import navigate as nv
from roomseg_jax.explore import outputs as out_io
from roomseg_jax.explore import replay, slots
from roomseg_jax.explore import sharding
from roomseg_jax.config import Config
from roomseg_jax.explore.door_sources import make_door_source
from roomseg_jax.explore.episode import Episode, explorable_from, finish, step_budget
from roomseg_jax.explore.policy import RoomPolicy
from roomseg_jax.explore.types import EnvAdapter, EpisodeSpec, Goal, GoalKind, ScanContext, SceneInfo
from roomseg_jax.sim.env import agent_keys
from roomseg_jax.sim.scene import bucket_shape

_COMPILED: dict = {}   # (env key, planner setup) -> (jitted rollout, jitted maps)


def clear_collision_marks(goal: Goal | None, reached: bool, goal_moves: int) -> bool:
    """Whether an agent's collision marks are forgotten before its next goal: after a goal that got
    no move at all (the marks may have boxed it in), or a missed route to a room (next room or
    escape: the marks may have sealed the doorway it needs)."""
    if goal is None or reached:
        return False
    return goal_moves == 0 or goal.kind in (GoalKind.NEXT_ROOM, GoalKind.ESCAPE)


def _metered(method):
    """A BatchRunner method whose compile time (``compile_cache.meter``) adds to ``self.compile``."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        snap = compile_cache.meter().snapshot()
        try:
            return method(self, *args, **kwargs)
        finally:
            for k, v in compile_cache.meter().since(snap).items():
                self.compile[k] += v
    return wrapper


class BatchRunner:
    """Runs a list of episodes on one stacked scene batch (``env`` + ``scenes`` padded alike).

    ``selector_factory(spec, shape) -> GoalSelector`` (default: ``RoomPolicy`` with the config's
    frontier and policy sections); ``detector``: a ``detector.DoorDetector`` for the "detector" door
    source (default: the shipped weights); ``kernels``: {"wavefront", "distance", "stg", "steer"}
    overrides of ``roomseg_jax.kernels`` (tests)."""

    def __init__(self, env: EnvAdapter, scenes: Any, infos: Sequence[SceneInfo], specs: Sequence[EpisodeSpec],
                 config: Config, out_dir, *, selector_factory: Callable | None = None, detector: Any = None,
                 seed: int = 0, kernels: dict | None = None):
        self.env, self.scenes, self.infos, self.config = env, scenes, list(infos), config
        self.out = out_dir
        self.specs = list(specs)
        self.seed = seed
        self.selector_factory = selector_factory or (
            lambda spec, shape: RoomPolicy(spec.start[:2], shape, config.frontier, config.policy, config.passages,
                                          reach_inflate_cells=min(config.nav.plan_inflate_cells,
                                                                  config.nav.tight_inflate_cells),
                                          view_range_cells=config.sensor_range_cells,
                                          extent=self.infos[spec.scene].passable.shape))
        self.doors = make_door_source(config, self.infos, detector)
        self.timers = dict(rollout=0.0, wavefront=0.0, detector=0.0, host=0.0, write=0.0)
        # slot_steps: rollout steps x device batch (agent_steps of it did work; the rest is waste)
        self.counts = dict(agent_steps=0, slot_steps=0, scans=0, rollouts=0, compactions=0)
        # compile: seconds tracing / lowering / compiling (or loading from the persistent cache) inside
        # precompile() and run(), from jax's monitoring events; part of the timers above, not beside them
        self.compile = dict(seconds=0.0, programs=0, hits=0, written=0)
        self.kernels = dict(kernels or {})
        k, run = self.kernels, config.runner
        # None: one device; else the batch split over a mesh (exact only for a batch-invariant env)
        self._mesh = sharding.runner_mesh(run.devices, len(self.specs)) if env.batch_invariant else None
        self._ndev = self._mesh.size if self._mesh is not None else 1
        ck = (env.cache_key, config.nav, config.forward_cells, config.scan_views, run.rollout_cap,
              tuple(sorted(k.items())), self._ndev)
        if ck not in _COMPILED:  # one compile per environment / planner setup, shared by every runner
            _COMPILED[ck] = (nv.make_rollout(lambda sc, st, a, *views: env.step(sc, st, a, *views), env.pose,
                                             lambda st: env.maps(st)["obstacle"], config.nav, run.rollout_cap,
                                             forward_cells=config.forward_cells, distance_fn=k.get("distance"),
                                             stg_fn=k.get("stg"), steer_fn=k.get("steer"),
                                             scan_turns=config.scan_views, view_shape=env.view_shape,
                                             axis_name=sharding.AXIS if self._mesh is not None else None,
                                             donate=True),
                             jax.jit(env.maps))
        self._rollout, self._maps = _COMPILED[ck]
        if self._mesh is not None:  # each device runs the rollout on its slice of the batch (shard_map)
            self._rollout = sharding.shard_rollout(self._rollout, self._mesh)
        self._compacting = run.compact and env.batch_invariant

    # ------------------------------------------------------------------ set-up
    def _todo(self) -> list[EpisodeSpec]:
        """The episodes not yet written (a killed run resumes with the rest)."""
        return [s for s in self.specs if not out_io.episode_done(self.out, s.k)]

    def _start(self, todo: list[EpisodeSpec]):
        """(episodes, env state, nav state, scenes) of a fresh batch, one slot per episode."""
        # scenes are padded at the bottom / right to the batch's largest grid (sim.scene.stack_scenes)
        # and up to the size bucket (``runner.size_buckets``): maps of many sizes share compiled programs
        used = {s.scene for s in todo}
        shape = tuple(max(self.infos[i].passable.shape[d] for i in used) for d in (0, 1))
        shape = bucket_shape(shape, self.config.runner.size_buckets)
        eps = []
        for slot, spec in enumerate(todo):
            info = self.infos[spec.scene]
            passable = np.zeros(shape, bool)
            passable[:info.passable.shape[0], :info.passable.shape[1]] = info.passable
            ep = Episode(spec=spec, slot=slot, budget=step_budget(info.passable, self.config.runner),
                         selector=self.selector_factory(spec, shape),
                         explorable=explorable_from(passable, spec.start[:2]))
            ep.trajectory.append(spec.start[:2].tolist())
            eps.append(ep)
        scenes = self.env.select(self.scenes, [e.spec.scene for e in eps], shape)
        # one key per episode, from the run's seed and the episode's index: its noise is the same in
        # any batch, at any slot, after a resume
        keys = agent_keys(jax.random.PRNGKey(self.seed), [e.spec.k for e in eps])
        state = self.env.reset(keys, scenes, np.stack([e.spec.start for e in eps]).astype(np.float32))
        nav = nv.init_nav(len(eps), shape, self.config.scan_views, self.env.view_shape,
                          extent=[self.infos[e.spec.scene].passable.shape for e in eps])
        if self._mesh is not None:  # slots: a multiple of the device count (held-still pads), split over them
            state, nav, scenes = sharding.place(slots.take_slots(
                self.env, eps, sharding.round_up(len(eps), self._ndev), state, nav, scenes), self._mesh)
        return eps, state, nav, scenes

    @_metered
    def precompile(self) -> float:
        """Compiles ahead what a run otherwise compiles the first time it needs it (warm-ups): the
        wavefront and distance at every ready-batch size (powers of two up to B) and window size
        (``frontiers.warm_up``), the door source's device calls at those sizes and, with compaction,
        the rollout, maps and goal set-up at every smaller batch size; returns the seconds spent."""
        t = time.perf_counter()
        todo = self._todo()
        if not todo:
            return 0.0
        eps, state, nav, scenes = self._start(todo)
        _, h, w = nav.collision.shape
        for nb in (1 << i for i in range((len(eps) - 1).bit_length() + 1)):
            fr.warm_up(nb, (h, w), self.kernels.get("wavefront"), self.kernels.get("distance"))
            if hasattr(self.doors, "warm_up"):   # a source of a test or a caller's own may have none
                self.doors.warm_up(nb, (h, w), self.config.scan_views)
        if not self._compacting:
            return time.perf_counter() - t
        nav = nav.replace(live=jnp.zeros_like(nav.live))  # nobody moves: each rollout returns at once
        run = self.config.runner
        sizes = slots.batch_sizes(int(nav.live.shape[0]), run.compact, run.compact_min)
        for nb in sharding.device_sizes(sizes, self._ndev)[1:]:
            st, na, sc = slots.take_slots(self.env, eps[:1], nb, state, nav, scenes)
            st, na = nv.donatable((st, na), keep=sc)
            st, na, _ = jax.block_until_ready(self._rollout(st, na, sc, np.int32(1)))  # takes over st, na
            jax.block_until_ready(self._maps(st))
            no = np.zeros(nb, bool)
            jax.block_until_ready(self._navigate_setup(na, [], None, no, no))
        return time.perf_counter() - t

    # ------------------------------------------------------------------ the loop
    @_metered
    def run(self, progress: Callable[..., None] | None = None) -> list[dict]:
        """Runs every episode not yet written; returns their metrics. ``progress(episodes, steps=0)``,
        if given, hears of each finished episode (``progress(1)``) and of the agent-steps of each
        rollout (``progress(0, steps=n)``; ``commands._progress.EpisodeBar``)."""
        todo = self._todo()
        if not todo:
            return []
        run = self.config.runner
        eps, state, nav, scenes = self._start(todo)
        b = int(nav.live.shape[0])   # device slots: the episodes, padded to a multiple of the devices
        t0 = time.perf_counter()
        results = []
        while any(not e.done for e in eps):
            live = [e for e in eps if not e.done]
            # 1. device: every agent drives and scans until enough of them wait for the host
            t = time.perf_counter()
            nb = slots.compact_size(len(live), b, run.compact_min) if self._compacting else b
            nb = sharding.round_up(nb, self._ndev)
            if nb < b:
                state, nav, scenes = slots.take_slots(self.env, live, nb, state, nav, scenes)
                if self._mesh is not None:
                    state, nav, scenes = sharding.place((state, nav, scenes), self._mesh)
                b = nb
                self.counts["compactions"] += 1
            min_wait = max(1, int(math.ceil(run.wake_fraction * len(live))))
            state, nav = nv.donatable((state, nav), keep=scenes)   # the rollout takes both over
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
                fwd = acts[:, e.slot] == nv.FORWARD
                e.trajectory.extend(tp[fwd, e.slot, :2].round(2).tolist())
            stepped = int(moves[[e.slot for e in live]].sum())
            self.counts["agent_steps"] += stepped
            if progress and stepped:
                progress(0, steps=stepped)
            ready = [e for e in live if waiting[e.slot]]  # just finished a scan: host work for these only
            if not ready:
                self.timers["host"] += time.perf_counter() - t
                continue
            self.counts["scans"] += int(scanned[[e.slot for e in ready]].sum())
            for e in ready:
                if e.goal is not None:
                    still = goal_moves[e.slot] == 0
                    e.idle = e.idle + 1 if (still and not reached[e.slot]) else 0
                    e.unmoved = e.unmoved + 1 if still else 0
                    e.selector.report(e.goal, bool(reached[e.slot]))
            # 2.-4. doors, batched wavefront + distance, goals
            m_all = {k: np.asarray(v) for k, v in self._maps(state).items()}
            poses = np.asarray(self.env.pose(state))
            goals = self._decide(ready, m_all, poses, trace, scanned)
            finished = np.zeros(b, bool)
            clear = np.zeros(b, bool)
            for e in ready:
                clear[e.slot] = clear_collision_marks(e.goal, bool(reached[e.slot]), int(goal_moves[e.slot]))
            for e in ready:
                m = {k: v[e.slot] for k, v in m_all.items()}
                e.record_coverage(m["explored"])
                if run.video:  # a replay frame after each scan (reads only; episode.finish writes it)
                    replay.record(e, m, poses[e.slot], self.infos[e.spec.scene].crop)
                g = goals[e.slot]
                reason = e.termination(g, run.max_idle, run.max_unmoved)
                if reason:
                    tw = time.perf_counter()
                    results.append(finish(e, m, reason, self.infos[e.spec.scene], self.config, self.out,
                                          wall_s=tw - t0))
                    self.timers["write"] += time.perf_counter() - tw
                    finished[e.slot] = True
                    if progress:
                        progress(1)
                else:
                    e.goal = g
            nav = self._navigate_setup(nav, ready, poses, finished, clear)
            self.timers["host"] += time.perf_counter() - t
        self.wall_s = time.perf_counter() - t0
        return results

    def _decide(self, ready: list[Episode], m_all: dict, poses: np.ndarray, views: dict,
                scanned: np.ndarray) -> dict[int, Goal]:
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
        door_lists = self.doors.offer(ready, m_all, poses, views, scanned)
        self.timers["detector"] += time.perf_counter() - t
        for j, e in enumerate(ready):
            s = e.slot
            ctx = ScanContext(free=m_all["free"][s], obstacle=m_all["obstacle"][s], explored=m_all["explored"][s],
                              robot_rc=poses[s, :2].astype(np.float64), new_doors=door_lists[s], step=e.steps,
                              wall=m_all["wall"][s], tall=m_all["tall"][s] if "tall" in m_all else None)
            ctxs[j] = ctx
            walls[j] = e.selector.walls(ctx)
            free_in[j], blocked[j], unknown[j] = fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored,
                                                                     walls[j], cfg.wave_inflate_cells)
            seeds[j] = fr.wave_seed(free_in[j], poses[s, :2])
            free_in[j, seeds[j, 0], seeds[j, 1]] = True  # the wave starts there even when boxed in
        t = time.perf_counter()
        wave, distf = self.kernels.get("wavefront"), self.kernels.get("distance")
        region, frontier = fr.room_regions(free_in, blocked, unknown, seeds, wave)
        dist = fr.robot_distances(region | frontier, seeds, distf)
        self.timers["wavefront"] += time.perf_counter() - t
        goals = {}
        for j, e in enumerate(ready):

            def recompute(new_walls, seed_rc=None, distances=False, j=j):
                """(region, frontier) of this episode's map with ``new_walls``, from the robot or from
                the cell ``seed_rc`` (a batch of one, not the whole padded batch again); with
                ``distances``, (region, frontier, dist) as the batched call gives them."""
                fi, bl, un = fr.wavefront_inputs(ctxs[j].free, ctxs[j].obstacle, ctxs[j].explored,
                                                 new_walls, cfg.wave_inflate_cells)
                seed = seeds[j] if seed_rc is None else fr.wave_seed(fi, np.asarray(seed_rc, np.float64))
                fi[seed[0], seed[1]] = True
                r, f = fr.room_regions(fi[None], bl[None], un[None], seed[None], wave)
                if not distances:
                    return r[0], f[0]
                return r[0], f[0], fr.robot_distances(r | f, seed[None], distf)[0]

            goals[e.slot] = e.selector.select(ctxs[j], region[j], frontier[j], dist[j], recompute)
            self.doors.keep(e.spec.k, e.selector.last_kept)
        return goals

    def _navigate_setup(self, nav, ready: list[Episode], poses, finished: np.ndarray, clear: np.ndarray):
        """Navigation orders for the episodes that just decided: goal, step budget, success radius,
        the cells the path must avoid; ``finished`` slots stop."""
        run, navp = self.config.runner, self.config.nav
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
                n = run.frontier_goal_steps
                radius[s] = navp.success_radius_cells if e.goal.radius_cells is None else e.goal.radius_cells
                topo = e.selector.topo
                if topo is not None:  # the goal is in the room: the path must not leave it through a door
                    avoid[s] = topo.door_walls(avoid.shape[1:], self.config.frontier.door_thickness)
            else:  # a route through doors: enough steps for its length, turns included
                radius[s] = navp.waypoint_radius_cells
                pts = [poses[s, :2]] + list(e.goal.waypoints or [e.goal.target_rc])
                length = sum(float(np.linalg.norm(np.asarray(a) - np.asarray(c))) for a, c in zip(pts, pts[1:]))
                n = run.frontier_goal_steps + int(math.ceil(1.5 * length / self.config.forward_cells))
            # leave room for the scan that follows, so that an episode ends near its budget
            budgets[s] = max(1, min(n, e.budget - e.steps - self.config.scan_views))
        return nv.set_goals(nav, which, goals, budgets, radius, finished, clear, avoid)

    def time_split(self) -> dict:
        """Seconds per phase: rollout (device: render + map + plan, scans included), wavefront (device),
        detector (door extraction incl. the detector), write (outputs), host (the rest of the host work);
        ``compile``: the compile seconds and programs (compiled or loaded from the cache) within them."""
        t = dict(self.timers)
        t["host"] = t["host"] - t["wavefront"] - t["detector"] - t["write"]  # host timer encloses those
        return dict(timers={k: round(v, 3) for k, v in t.items()}, counts=dict(self.counts),
                    wall_s=round(getattr(self, "wall_s", 0.0), 3),
                    compile=dict(self.compile, seconds=round(self.compile["seconds"], 3)))
