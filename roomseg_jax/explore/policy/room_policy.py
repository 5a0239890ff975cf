"""The overall exploration policy (paper Sec. III-D) and the goal-selection protocol of the runner.

After every 360-degree scan the runner asks each episode's :class:`GoalSelector` for its next goal in
two phases, so that the grid work of all episodes runs batched on the device in between:

1. ``walls(ctx) -> bool[H, W]``: the virtual walls the wavefront must not cross (room-bounded
   exploration: every known door; a plain frontier explorer: nothing);
2. the runner computes, batched, the wavefront ``region`` / ``frontier`` and the geodesic distance
   ``dist`` from the robot through region + frontier;
3. ``select(ctx, region, frontier, dist) -> Goal``.

:class:`RoomPolicy` is the paper's method; :meth:`RoomPolicy.select` is the decision on one screen, its
four rules are in :func:`decide`:
escape (go back to the nearest waypoint of the room being explored), keep exploring (best frontier
cluster in the room), head for the next room (least metric route along waypoints), done (every room
explored). Beyond the paper, after each scan's topology update it cuts the room being explored at
its passages (``room_split.split_current``: open-plan boundaries with no door), so that a region
that turns out to be two rooms is explored as two. Before it says done, :meth:`RoomPolicy.select` checks what "every room explored" claims
(``PolicyParams.stop_check``): a room with unobserved space behind its doors is reopened (at most
``max_reopen`` times), and the rooms still left are reported (:meth:`RoomPolicy.rooms_left`), so an
episode that ends while the robot could not reach a room says so. A frontier goal the planner
finds no path to (seen through a gap the robot does not fit) is followed by a trip to the reachable
cell nearest it and a scan there (``PolicyParams.approach_unreachable``). Last, before a room closes,
a pocket of unseen floor that only a gap narrower than the robot opens onto gets a view goal: the cell
of the room from which a scan sees the most of it (``PolicyParams.view_goals``, ``explore/policy/views.py``),
and an exit seen only as a sliver a mouth goal; the last fallback before done is the map-wide stop
check (``PolicyParams.stop_map_check``, ``explore/policy/reachable_unknown.py``, issue 40). Baselines (WFD / FFD in
``roomseg_jax.baselines``) implement the same protocol. The within-room goal finders are in
``room_goals.py``, the checks before a room is left behind (seen from outside, the stop check, the
rooms left) in ``room_checks.py``.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable, Sequence

import numpy as np

from roomseg_jax.config import PolicyParams
from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.policy import reachable_unknown
from roomseg_jax.explore.policy.room_checks import RoomChecks
from roomseg_jax.explore.policy.room_goals import RoomGoals
from roomseg_jax.explore.rooms import split as room_split
from roomseg_jax.explore.rooms.passages import PassageParams
from roomseg_jax.explore.rooms.topology import TopologyMap, UpdateResult
from roomseg_jax.morphology import draw_segment
from roomseg_jax.explore.types import Goal, GoalKind, Recompute, ScanContext


def nearest(points: Sequence[np.ndarray], rc: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, np.float64)
    return pts[int(np.argmin(((pts - rc) ** 2).sum(1)))]


def decide(topo: TopologyMap, res: UpdateResult, frontier_goal: np.ndarray | None,
           robot_rc: np.ndarray, seen_from_outside: Callable[[int], bool] | None = None,
           order: str = "nearest") -> Goal:
    """The four rules of Sec. III-D on an updated topology map (mutates statuses / current node).

    ``seen_from_outside(node) -> bool`` (optional): whether an unexplored room is already fully seen
    (it may record the room's region); such rooms are marked explored and not driven to.
    ``order``: how rule 3 picks the next room (``TopologyMap.next_room``)."""
    cur = topo.current
    if res.escaped:  # rule 1: escape -> nearest waypoint of the original node
        return Goal(GoalKind.ESCAPE, nearest(topo.anchors(cur), robot_rc), node=cur)
    if frontier_goal is not None:  # rule 2: keep exploring
        return Goal(GoalKind.FRONTIER, np.asarray(frontier_goal, np.float64), node=cur)
    topo.set_explored(cur)
    nxt = topo.next_room(robot_rc, order=order)
    while nxt is not None and seen_from_outside is not None and seen_from_outside(nxt[0]):
        topo.set_explored(nxt[0])
        nxt = topo.next_room(robot_rc, order=order)
    if nxt is None:  # unexplored nodes no route reaches (e.g. created on an escape): nearest seed
        rest = []
        for n in topo.nodes_with("unexplored"):
            if seen_from_outside is not None and seen_from_outside(n):
                topo.set_explored(n)
            else:
                rest.append(n)
        if rest:
            seeds = [topo.graph.nodes[n]["seed"] for n in rest]
            i = int(np.argmin([np.sum((s - robot_rc) ** 2) for s in seeds]))
            nxt = (rest[i], [seeds[i]])
    if nxt is not None:  # rule 3: next room
        node, wps = nxt
        topo.enter(node)
        return Goal(GoalKind.NEXT_ROOM, np.asarray(wps[-1], np.float64), tuple(wps), node=node)
    return Goal(GoalKind.DONE)  # rule 4: every node explored


class _SelectGrids:
    """The grids one ``select`` may need, each computed once, when first asked for (after the
    topology update and the split have moved the doors): ``door_walls`` bool[H, W] (every known door
    drawn as a wall), ``blocked`` bool[H, W] (the cells the wavefront may not enter with those walls,
    ``frontiers.wavefront_inputs``) and ``scan_walls`` bool[H, W] (the known doors and this scan's
    new ones, :meth:`RoomPolicy.walls`)."""

    def __init__(self, policy: RoomPolicy, ctx: ScanContext):
        self._policy, self._ctx = policy, ctx

    @functools.cached_property
    def door_walls(self) -> np.ndarray:
        return self._policy.topo.door_walls(self._ctx.free.shape, self._policy.frontier_params.door_thickness)

    @functools.cached_property
    def blocked(self) -> np.ndarray:
        ctx = self._ctx
        return fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored, self.door_walls,
                                   self._policy.frontier_params.wave_inflate_cells)[1]

    @functools.cached_property
    def scan_walls(self) -> np.ndarray:
        return self._policy.walls(self._ctx)


class RoomPolicy(RoomGoals, RoomChecks):
    """The paper's active room segmentation policy for one episode (implements GoalSelector).

    ``frontier_params``: the within-room exploration's clustering and cost (Sec. III-B);
    ``policy_params``: the rules (Sec. III-D); ``passages``: the online passage split (None, or not
    ``enabled`` and ``online``: none); ``reach_inflate_cells``: the planner's tightest obstacle
    inflation; ``view_range_cells``: the depth sensor's range; ``extent``: (rows, cols) of the map
    inside the padded ``shape``. The within-room goal finders are in ``room_goals.RoomGoals``, the
    checks before a room is left behind in ``room_checks.RoomChecks``."""

    def __init__(self, start_rc: Sequence[float], shape: tuple[int, int],
                 frontier_params: fr.FrontierParams = fr.FrontierParams(),
                 policy_params: PolicyParams = PolicyParams(), passages: PassageParams | None = None,
                 reach_inflate_cells: int = 2, view_range_cells: float = 60.0,
                 extent: tuple[int, int] | None = None):
        self.topo = TopologyMap(start_rc)
        # the planner's tightest obstacle inflation (``NavParams``): the cells it can drive to
        self.reach_inflate_cells = int(reach_inflate_cells)
        self.view_range_cells = float(view_range_cells)   # the depth sensor's range (``Config.sensor_range_cells``)
        self._views: dict[int, int] = {}          # node -> view goals issued in it (:meth:`_view_goal`)
        # (rows, cols) of the map inside the grid, which a batch pads with unknown cells: a view goal
        # looks no further, so that it is the same whatever the batch (None: the whole grid)
        self.extent = tuple(shape) if extent is None else (int(extent[0]), int(extent[1]))
        self.frontier_params = frontier_params
        self.policy_params = policy_params
        # the online passage split (``room_split.split_current``): with ``passages.enabled`` and ``.online``
        self.passages = passages if passages is not None and passages.enabled and passages.online else None
        self.refused_passages: list[np.ndarray] = []   # midpoints of passages a loop undid: not cut again
        self._split_tried: dict[int, int] = {}          # node -> its region's cells at the last split try
        self._split_memo: dict = {}   # candidate cuts' side radii by window (``narrowness.local_radii``)
        self.blacklist = np.zeros(shape, bool)   # cells around frontier goals already tried
        self.max_escapes = policy_params.max_escapes
        self.min_progress_cells = policy_params.min_progress_cells
        self.min_room_cells = policy_params.min_room_cells
        self._missed: np.ndarray | None = None   # float[2] last frontier goal, not reached: judged at the next select
        self._goal_dist = np.inf                  # its geodesic distance (cells) when it was chosen
        self._issued_rc: np.ndarray | None = None  # the robot's cell when the last goal was issued
        self._approaching = False                 # the last goal is an approach (:meth:`_approach`)
        self._escapes = 0
        # last NEXT_ROOM / ESCAPE goal and its distance when set; kept only while it was missed (report)
        self._route: tuple[Goal, float] | None = None
        self.history: list[Goal] = []
        self.last_kept: list[int] = []           # indices of the last scan's new doors the map kept
        # what the stop check knows (rooms_left): rooms given up unfinished (node -> why; dropped once
        # the robot stands in the room or a check finds it seen whole), the rooms the robot stood in,
        # how often each room was reopened, and the rooms the last check left (node -> why)
        self.given_up: dict[int, str] = {}
        self.visited: set[int] = set()
        self.reopened: dict[int, int] = {}
        self.left: dict[int, str] = {}
        self._unseen_anchor: np.ndarray | None = None   # the anchor whose view the last judgement failed on
        # issue 40: the map-wide stop check (the last fallback) and the rooms' mouth goals
        self.stop = reachable_unknown.StopCheck(shape, self.extent, inflate_cells=self.reach_inflate_cells,
                                                sight_cells=policy_params.stop_sight_cells,
                                                min_cells=policy_params.stop_min_cells,
                                                range_cells=self.view_range_cells, n_rays=policy_params.view_rays,
                                                tried_radius=frontier_params.blacklist_radius)
        self.emit = self.topo.emit   # the runner's event log (``run.bookkeeping.EpisodeEvents``); observation only

    @classmethod
    def from_config(cls, config, start_rc: Sequence[float], shape: tuple[int, int],
                    extent: tuple[int, int] | None = None) -> RoomPolicy:
        """The policy of one episode of a run with ``config`` (``roomseg_jax.config.Config``): its
        frontier, policy and passages sections, the planner's tightest inflation, the sensor's range."""
        return cls(start_rc, shape, config.frontier, config.policy, config.passages,
                   reach_inflate_cells=min(config.nav.plan_inflate_cells, config.nav.tight_inflate_cells),
                   view_range_cells=config.sensor_range_cells, extent=extent)

    def walls(self, ctx: ScanContext) -> np.ndarray:
        """bool[H, W]: the wavefront's virtual walls, every known door and this scan's new ones."""
        w = self.topo.door_walls(ctx.free.shape, self.frontier_params.door_thickness)
        for d in ctx.new_doors:
            draw_segment(w, d.ends[0], d.ends[1], self.frontier_params.door_thickness)
        return w

    def select(self, ctx: ScanContext, region: np.ndarray, frontier: np.ndarray, dist: np.ndarray,
               recompute: Recompute | None) -> Goal:
        """The decision of Sec. III-D after a scan: escape back into the room being explored, keep
        exploring it (the within-room goal), head for the next room, or done. ``region`` /
        ``frontier`` bool[H, W] and ``dist`` float[H, W] (cells): this scan's bounded wavefront from
        the robot with :meth:`walls` and the geodesic distance through both; ``recompute``: the same
        for this episode with other walls (``types.Recompute``; None: no room judged from outside, no
        stop check)."""
        res = self._update_topology(ctx, region, recompute)   # loop / escape checks, merges, new doors
        resumed = self._resumed_route(ctx.robot_rc)
        if resumed is not None and res.escaped and not res.merged and self.topo.current == resumed.node:
            return self._issue(resumed, ctx.robot_rc)        # still on its way: the same route again
        region, frontier, dist = self._walls_moved(ctx, res, region, frontier, dist, recompute)
        grids = _SelectGrids(self, ctx)
        seen = None   # seen(node): the room is already seen whole from outside (marked explored, not visited)
        if self.policy_params.skip_seen_rooms and recompute is not None:
            seen = lambda node: self._seen_from_outside(node, grids.door_walls, grids.blocked,  # noqa: E731
                                                        ctx.explored, recompute)
        res = self._escape_or_carry_on(res, seen)
        goal_rc, viewing, dist = self._room_goal(ctx, res, grids, region, frontier, dist)
        goal = decide(self.topo, res, goal_rc, np.asarray(ctx.robot_rc, np.float64), seen,
                      self.policy_params.next_room_order)        # rules 1-4
        if viewing and goal.kind == GoalKind.FRONTIER:
            goal = dataclasses.replace(goal, radius_cells=self.policy_params.view_radius_cells)
        if goal.kind == GoalKind.DONE and recompute is not None:
            goal = self._stop_check(ctx, grids.door_walls, grids.blocked, recompute)
        if goal.kind == GoalKind.DONE and self.policy_params.stop_map_check:   # issue 40: the last fallback
            pose = self.stop.goal(ctx.explored, ctx.obstacle, ctx.robot_rc)
            if pose is not None:
                goal = Goal(GoalKind.FRONTIER, pose, node=self.topo.current,
                            radius_cells=self.policy_params.view_radius_cells)
                self.emit("fallback_fired", reason="map-wide stop check", rc=pose, room=self.topo.current)
        if goal.kind == GoalKind.FRONTIER:
            self._goal_dist = float(dist[int(goal.target_rc[0]), int(goal.target_rc[1])])
        return self._issue(goal, ctx.robot_rc)

    def _update_topology(self, ctx: ScanContext, region: np.ndarray, recompute: Recompute | None) -> UpdateResult:
        """The topology map's update after a scan (Sec. III-C: loop check and merges, escape check,
        this scan's doors as edges to new nodes), and what the policy records of it."""
        topo = self.topo

        def region_of():  # after a merge: known doors (minus the dropped ones) and this scan's doors
            return recompute(self.walls(ctx))[0]

        passages_before = {k: d for k, d in topo.doors.items() if d.kind == "passage"}
        res = topo.update(region, ctx.new_doors, ctx.robot_rc, region_of=region_of)
        # a passage a loop undid joined one room: the same cut is not made again
        self.refused_passages += [(d.p + d.q) / 2 for k, d in passages_before.items() if k not in topo.doors]
        self.last_kept = [i for i in range(len(ctx.new_doors)) if i not in res.rejected]
        self.visited.add(res.robot_node)
        if not res.escaped:
            self.given_up.pop(topo.current, None)   # it stands in the room: not given up any more
        return res

    def _walls_moved(self, ctx: ScanContext, res: UpdateResult, region, frontier, dist,
                     recompute: Recompute | None):
        """(region, frontier, dist) again where the update or the online split moved the walls."""
        thickness = self.frontier_params.door_thickness
        if (res.merged or res.rejected) and recompute is not None:
            # walls moved (a loop opened one; a door the map did not keep is no wall: drawn, it had
            # cut this scan's region short and hidden the frontier behind it): the frontier and the
            # distances come from the region with the kept doors only
            region, frontier, dist = recompute(self.topo.door_walls(ctx.free.shape, thickness), distances=True)
        if not res.escaped and recompute is not None and self._split_online(ctx):
            # the room turned out to be rooms: this one is the robot's part, the others wait behind passages
            region, frontier, dist = recompute(self.topo.door_walls(ctx.free.shape, thickness), distances=True)
        return region, frontier, dist

    def _escape_or_carry_on(self, res: UpdateResult, seen) -> UpdateResult:
        """Rule 1's count: an escape in a row; past ``max_escapes``, or when the room it left has
        nothing left to see (``seen``), the robot carries on from where it stands (no escape)."""
        topo = self.topo
        if not res.escaped:
            self._escapes = 0
            return res
        self._escapes += 1
        # it cannot get back, or the room it left has nothing left to see: carry on from where it stands
        cannot = self._escapes > self.max_escapes
        if cannot or (seen is not None and seen(topo.current)):
            if cannot:   # given up unfinished: the stop check looks at it again (rooms_left)
                self.given_up[topo.current] = ("could not get back" if topo.current in self.visited
                                               else "unreachable")
            topo.set_explored(topo.current)
            topo.enter(res.robot_node)
            res = dataclasses.replace(res, escaped=False)
            # the room it carries on from gets its own escapes: a count left over from the room
            # given up gave up every later room at its first missed trip, unvisited
            self._escapes = 0
        return res

    def _room_goal(self, ctx: ScanContext, res: UpdateResult, grids: _SelectGrids, region, frontier, dist):
        """(goal_rc float[2] or None, whether it is a view goal, dist): rule 2's goal in the room, in
        this order: the reachable cell nearest a frontier goal the planner found no path to
        (:meth:`_approach`), the best frontier cluster, the room's open rim (``frontiers.rim_goal``,
        which may give ``dist`` anew), the room's last look (:meth:`_view_goal`), the room's mouth onto
        never-observed space seen as a sliver (``reachable_unknown.StopCheck.mouth_goal``, issue 40). None
        while escaping."""
        approaching, self._approaching = self._approaching, False
        if res.escaped:
            return None, False, dist
        goal_rc, viewing = None, False
        robot = np.asarray(ctx.robot_rc, np.float64)
        missed = self._missed
        unmoved = self._issued_rc is not None and np.hypot(*(robot - self._issued_rc)) < 0.5
        if (self._judge_missed(dist, region) and unmoved and not approaching
                and self.policy_params.approach_unreachable):
            # dropped without a single move: the planner found no path to it
            goal_rc = self._approach(ctx.obstacle, grids.door_walls, missed, robot)
            self._approaching = goal_rc is not None
            if self._approaching:
                self.emit("fallback_fired", reason="approach unreachable", rc=goal_rc, room=self.topo.current)
        if goal_rc is None:
            goal_rc = self._frontier_goal(frontier, dist, robot)
        if goal_rc is None:
            # the rim must not run out through a door: this scan's new doors block too
            goal_rc, dist = fr.rim_goal(region, grids.blocked | grids.scan_walls, ctx.explored, dist,
                                        lambda m, d: self._frontier_goal(m, d, robot), self.frontier_params)
            if goal_rc is not None:
                self.emit("fallback_fired", reason="rim goal", rc=goal_rc, room=self.topo.current)
        if goal_rc is None and self.policy_params.view_goals:
            goal_rc = self._view_goal(ctx.obstacle, grids.scan_walls, ctx.explored, region, robot)
            viewing = goal_rc is not None
            if viewing:
                self.emit("fallback_fired", reason="view goal", rc=goal_rc, room=self.topo.current)
        if goal_rc is None and self.policy_params.mouth_goals:   # issue 40 item 2: an exit seen as a sliver
            goal_rc = self.stop.mouth_goal(ctx.explored, ctx.obstacle, robot, region, grids.scan_walls)
            viewing = goal_rc is not None
            if viewing:
                self.emit("fallback_fired", reason="mouth goal", rc=goal_rc, room=self.topo.current)
        return goal_rc, viewing, dist

    def _split_online(self, ctx: ScanContext) -> bool:
        """Splits the exploring room at its passages (``room_split.split_current``) when its region has
        grown by ``passages.online_every_cells`` and by ``online_growth`` of itself since the last try
        (the cost grows with the region); whether it split."""
        p = self.passages
        if p is None or ctx.wall is None:
            return False
        node = self.topo.current
        region = self.topo.graph.nodes[node]["region"]
        size = int(region.sum()) if region is not None else 0
        last = self._split_tried.get(node)
        if last is not None and size - last < max(p.online_every_cells, p.online_growth * last):
            return False
        self._split_tried[node] = size
        added = room_split.split_current(self.topo, ctx.explored & ~ctx.wall, ctx.wall, ctx.explored, ctx.free,
                                         ctx.robot_rc, p, self.frontier_params.door_thickness, self.refused_passages,
                                         memo=self._split_memo, tall=ctx.tall)
        if added:   # its region is the robot's part now: the next try counts from that
            self._split_tried[node] = int(self.topo.graph.nodes[node]["region"].sum())
        return bool(added)

    def _issue(self, goal: Goal, robot_rc) -> Goal:
        self._route = None
        self._issued_rc = np.asarray(robot_rc, np.float64)
        self._approaching &= goal.kind == GoalKind.FRONTIER
        if goal.kind in (GoalKind.NEXT_ROOM, GoalKind.ESCAPE):
            self._route = (goal, float(np.hypot(*(np.asarray(goal.target_rc) - robot_rc))))
        self.history.append(goal)
        return goal

    def _resumed_route(self, robot_rc) -> Goal | None:
        """The last route goal (next room, or back to the room) again, when its rollout ended short of
        it yet at least ``min_progress_cells`` nearer (straight line): its step budget comes from the
        waypoint chain, which a winding path outruns; without this the robot, still on its way, counts
        as outside its room, and a missed escape gives the room up unvisited. Each resumption needs
        the robot nearer than the last, so the trip ends (measurements: docs/DECISIONS.md 6.3)."""
        if self._route is None:
            return None
        goal, before = self._route
        now = float(np.hypot(*(np.asarray(goal.target_rc) - robot_rc)))
        return goal if before - now >= self.min_progress_cells else None

    def report(self, goal: Goal, reached: bool) -> None:
        """A frontier goal reached (and scanned from) is not chosen again: its disk goes on the
        blacklist. A missed one is judged by the progress toward it at the next select
        (:meth:`_judge_missed`). Both bound the goals a room can take, so every room finishes."""
        self._missed = None
        if reached or goal.kind not in (GoalKind.NEXT_ROOM, GoalKind.ESCAPE):
            self._route = None   # only a missed route may be resumed (:meth:`_resumed_route`)
        if goal.kind == GoalKind.ESCAPE and not reached:
            # a missed way back that is not resumed (no progress) is one the robot cannot drive: give
            # up escaping at the next scan instead of spending up to max_escapes more scans on it
            self._escapes = self.max_escapes
        if goal.kind != GoalKind.FRONTIER:
            return
        if reached:
            fr.blacklist_disk(self.blacklist, goal.target_rc, self.frontier_params.blacklist_radius)
        else:
            self._missed = np.asarray(goal.target_rc, np.float64)
