"""Batch runner: B episodes (any mix of scenes and starts) explore together until each is done.

One round of the loop (paper Sec. III; ``docs/ARCHITECTURE.md``, "one scan round"):

1. device: one navigation rollout (``navigate.make_rollout``) for the whole batch: each agent drives
   to its goal, then scans 360 degrees (inside the same loop), then waits; the rollout returns as
   soon as ``wake_fraction`` of the live agents wait (or after ``rollout_cap`` steps);
2. host, for the episodes that just finished a scan only: one map transfer, then their doors from
   the door source (``doors.sources``: one detector call for all their views);
3. device: the bounded wavefront and the geodesic distance from each of those robots, batched;
4. host: each of those episodes' selector (``policy.room_policy.RoomPolicy`` by default) updates its topology
   map and returns its goal (``types.GoalSelector``); episodes that are done or out of steps are
   finished and written at once (``episode.finish``), the others get navigation orders.

As episodes end the running ones move into a smaller device batch (``slots``); episodes whose
outputs exist are skipped, so a killed run resumes without losing or repeating any. Beside the
loop: what it records and no decision reads (steps, trajectory, idle counts, coverage, replay
frames, timers, the compile meter) in ``bookkeeping``; the batched wavefront and the selector's
``recompute`` (``wavefront.EpisodeWavefront``) in ``wavefront``; the compiled rollout in ``programs``.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.explore import navigate as nv
from roomseg_jax.config import Config
from roomseg_jax.explore.doors.sources import make_door_source
from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.policy.room_policy import RoomPolicy
from roomseg_jax.explore.run import bookkeeping as bk
from roomseg_jax.explore.run import outputs as out_io
from roomseg_jax.explore.run import sharding, slots
from roomseg_jax.explore.run import wavefront as wf
from roomseg_jax.explore.run.episode import Episode, explorable_from, finish, step_budget
from roomseg_jax.explore.run.programs import rollout_programs
from roomseg_jax.explore.types import EnvAdapter, EpisodeSpec, Goal, GoalKind, ScanContext, SceneInfo
from roomseg_jax.sim.env import agent_keys
from roomseg_jax.sim.scene import bucket_shape


def clear_collision_marks(goal: Goal | None, reached: bool, goal_moves: int) -> bool:
    """Whether an agent's collision marks are forgotten before its next goal: after a goal that got
    no move at all (the marks may have boxed it in), or a missed route to a room (next room or
    escape: the marks may have sealed the doorway it needs)."""
    if goal is None or reached:
        return False
    return goal_moves == 0 or goal.kind in (GoalKind.NEXT_ROOM, GoalKind.ESCAPE)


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
        self.selector_factory = selector_factory or (lambda spec, shape: RoomPolicy.from_config(
            config, spec.start[:2], shape, extent=self.infos[spec.scene].passable.shape))
        self.doors = make_door_source(config, self.infos, detector)
        self.meters = bk.RunMeters()
        self.kernels = dict(kernels or {})
        # None: one device; else the batch split over a mesh (exact only for a batch-invariant env)
        self._mesh = sharding.runner_mesh(config.runner.devices, len(self.specs)) if env.batch_invariant else None
        self._ndev = self._mesh.size if self._mesh is not None else 1
        self._rollout, self._maps = rollout_programs(env, config, self.kernels, self._ndev, self._mesh is not None)
        if self._mesh is not None:  # each device runs the rollout on its slice of the batch (shard_map)
            self._rollout = sharding.shard_rollout(self._rollout, self._mesh)
        self._compacting = config.runner.compact and env.batch_invariant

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

    @bk.metered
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
    @bk.metered
    def run(self, progress: Callable[..., None] | None = None) -> list[dict]:
        """Runs every episode not yet written; returns their metrics. ``progress(episodes, steps=0)``,
        if given, hears of each finished episode (``progress(1)``) and of the agent-steps of each
        rollout (``progress(0, steps=n)``; ``commands._progress.EpisodeBar``)."""
        todo = self._todo()
        if not todo:
            return []
        run, meters = self.config.runner, self.meters
        eps, state, nav, scenes = self._start(todo)
        for e in eps:   # each episode's events.jsonl: one callback for its selector and topology map
            e.events = bk.EpisodeEvents(e, self.infos[e.spec.scene].frame, self.out)
            e.events.attach(e.selector)
        t0 = time.perf_counter()
        results = []
        while any(not e.done for e in eps):
            live = [e for e in eps if not e.done]
            # 1. device: every agent drives and scans until enough of them wait for the host
            with meters.timed("rollout"):
                state, nav, scenes = self._compact(live, state, nav, scenes)
                min_wait = max(1, int(math.ceil(run.wake_fraction * len(live))))
                state, nav = nv.donatable((state, nav), keep=scenes)   # the rollout takes both over
                state, nav, trace = self._rollout(state, nav, scenes, np.int32(min_wait))
                meters.counts["rollouts"] += 1
                meters.counts["slot_steps"] += int(trace["n_steps"]) * int(nav.live.shape[0])
            with meters.timed("host"):
                stepped = bk.record_rollout(live, nav, trace)
                meters.counts["agent_steps"] += stepped
                if progress and stepped:
                    progress(0, steps=stepped)
                waiting, scanned = np.asarray(nav.waiting), np.asarray(nav.scanned)
                ready = [e for e in live if waiting[e.slot]]  # just finished a scan: host work for these only
                if not ready:
                    continue
                meters.counts["scans"] += int(scanned[[e.slot for e in ready]].sum())
                reached, goal_moves = np.asarray(nav.reached), np.asarray(nav.goal_moves)
                clear = np.zeros(reached.shape[0], bool)
                for e in (e for e in ready if e.goal is not None):
                    bk.record_goal_outcome(e, bool(reached[e.slot]), int(goal_moves[e.slot]))
                    e.selector.report(e.goal, bool(reached[e.slot]))
                    clear[e.slot] = clear_collision_marks(e.goal, bool(reached[e.slot]), int(goal_moves[e.slot]))
                # 2.-4. doors, batched wavefront + distance, goals
                m_all = {k: np.asarray(v) for k, v in self._maps(state).items()}
                poses = np.asarray(self.env.pose(state))
                goals = self._decide(ready, m_all, poses, trace, scanned)
                finished = np.zeros(reached.shape[0], bool)
                for e in ready:
                    m = {k: v[e.slot] for k, v in m_all.items()}
                    bk.record_scan(e, m, poses[e.slot], self.infos[e.spec.scene].crop, run.video)
                    reason = e.termination(goals[e.slot], run.max_idle, run.max_unmoved)
                    if reason:
                        results.append(self._finish(e, m, reason, t0))
                        finished[e.slot] = True
                        if progress:
                            progress(1)
                    else:
                        e.goal = goals[e.slot]
                nav = self._navigate_setup(nav, ready, poses, finished, clear)
        meters.wall_s = time.perf_counter() - t0
        return results

    def _compact(self, live: list[Episode], state, nav, scenes):
        """The running episodes gathered into a smaller device batch, when compaction pays (``slots``)."""
        b = int(nav.live.shape[0])
        nb = slots.compact_size(len(live), b, self.config.runner.compact_min) if self._compacting else b
        nb = sharding.round_up(nb, self._ndev)
        if nb < b:
            state, nav, scenes = slots.take_slots(self.env, live, nb, state, nav, scenes)
            if self._mesh is not None:
                state, nav, scenes = sharding.place((state, nav, scenes), self._mesh)
            self.meters.counts["compactions"] += 1
        return state, nav, scenes

    def _finish(self, e: Episode, m: dict, reason: str, t0: float) -> dict:
        """Writes a finished episode (``episode.finish``) and returns its metrics."""
        tw = time.perf_counter()
        with self.meters.timed("write"):
            return finish(e, m, reason, self.infos[e.spec.scene], self.config, self.out, wall_s=tw - t0)

    def _decide(self, ready: list[Episode], m_all: dict, poses: np.ndarray, views: dict,
                scanned: np.ndarray) -> dict[int, Goal]:
        """Doors, batched wavefront + distance, then the goal of every episode that just scanned.

        ``scanned`` bool[B]: whether the slot's wait follows a scan; one that skipped it (its goal
        ended without a move, ``navigate``) has no new views, hence no new doors, this time."""
        with self.meters.timed("detector"):
            door_lists = self.doors.offer(ready, m_all, poses, views, scanned)
        ctxs = [ScanContext(free=m_all["free"][e.slot], obstacle=m_all["obstacle"][e.slot],
                            explored=m_all["explored"][e.slot], robot_rc=poses[e.slot, :2].astype(np.float64),
                            new_doors=door_lists[e.slot], step=e.steps, wall=m_all["wall"][e.slot],
                            tall=m_all["tall"][e.slot] if "tall" in m_all else None) for e in ready]
        walls = [e.selector.walls(ctx) for e, ctx in zip(ready, ctxs)]
        inflate, wave, distance = self.config.frontier.wave_inflate_cells, self.kernels.get("wavefront"), self.kernels.get("distance")
        with self.meters.timed("wavefront"):
            region, frontier, dist, seeds = wf.batched_regions(ctxs, walls, [poses[e.slot, :2] for e in ready],
                                                               inflate, wave, distance)
        goals = {}
        for j, e in enumerate(ready):
            recompute = wf.EpisodeWavefront(ctxs[j], seeds[j], inflate, wave, distance)
            goals[e.slot] = g = e.selector.select(ctxs[j], region[j], frontier[j], dist[j], recompute)
            if e.events is not None:
                e.events("goal_chosen", room=g.node if g.node >= 0 else None, rc=g.target_rc,
                         detail=dict(kind=g.kind.value))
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
        """Seconds per phase, counters and compile work of this runner (``bookkeeping.RunMeters``)."""
        return self.meters.split()
