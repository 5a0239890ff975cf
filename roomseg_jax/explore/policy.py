"""The overall exploration policy (paper Sec. III-D) and the goal-selection protocol of the runner.

After every 360-degree scan the runner asks each episode's :class:`GoalSelector` for its next goal in
two phases, so that the grid work of all episodes runs batched on the device in between:

1. ``walls(ctx) -> bool[H, W]``: the virtual walls the wavefront must not cross (room-bounded
   exploration: every known door; a plain frontier explorer: nothing);
2. the runner computes, batched, the wavefront ``region`` / ``frontier`` and the geodesic distance
   ``dist`` from the robot through region + frontier;
3. ``select(ctx, region, frontier, dist) -> Goal``.

:class:`RoomPolicy` is the paper's method; its four rules are in :func:`decide`:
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
of the room from which a scan sees the most of it (``PolicyParams.view_goals``, ``explore/views.py``). Baselines (WFD / FFD in
``roomseg_jax.baselines``) implement the same protocol.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable, Sequence

import numpy as np
from scipy import ndimage

from roomseg_jax import config_rules
from roomseg_jax.explore import frontiers as fr
from roomseg_jax.explore import reachable_unknown, room_split, views
from roomseg_jax.explore.passages import PassageParams
from roomseg_jax.explore.topology import (EXPLORING, UNEXPLORED, TopologyMap, UpdateResult,
                                          draw_segment, in_region)
from roomseg_jax.explore.types import Goal, GoalKind, ScanContext
from roomseg_jax.morphology import cells as grid_cells, dilate_square


@dataclasses.dataclass(frozen=True)
class PolicyParams:
    """The overall policy's rules (paper Sec. III-D and what this project adds to them)."""

    max_escapes: int = 3             # escapes in a row before the room left is given up
    min_progress_cells: float = 5.0  # a missed goal or route counts as progress when this much nearer (one step)
    min_room_cells: int = 400        # regions judged from outside under this size are pockets or slivers (1 m2)
    next_room_order: str = "tour"    # "tour": first room of the shortest open tour over the unexplored
                                     # rooms; "nearest": the paper's least route length (``TopologyMap.next_room``),
                                     # which leaves a room beside the path for a trip back
    skip_seen_rooms: bool = True     # a room seen whole through its door is marked explored, not visited
    seen_from_anchors: bool = True   # ... judged on the view from each of its anchors (seed and entry
                                     # waypoints); False: from its seed alone, which may lie in another room
    stop_check: bool = True          # "done" only when no room has unobserved space behind its doors: such
                                     # a room is reopened and visited again; False: the paper's stop (every
                                     # node explored), what is left only reported
    max_reopen: int = 1              # times the stop check reopens one room before leaving it (reported)
    approach_unreachable: bool = True  # a frontier goal the planner cannot reach (the robot did not move):
                                     # drive to the reachable cell nearest it and scan there, once
                                     # (:meth:`RoomPolicy._approach`); False: only blacklisted
    view_goals: bool = True          # before a room closes, drive to the reachable cell that sees the most
                                     # never-observed floor of it and scan there (``explore/views.py``)
    view_min_cells: int = 200        # ... when that view reveals at least this many cells (0.5 m2)
    view_max_per_room: int = 2       # ... at most this many times per room
    view_max_pocket_cells: int = 2000  # ... into a pocket of unseen floor of at most this many cells (5 m2):
                                     # a larger one is the unexplored rest of the building
    view_rays: int = 180             # rays of a candidate view's 360-degree scan (2 degrees apart)
    view_spacing_cells: int = 3      # candidate views: every this-many-th reachable cell
    view_near_share: float = 0.8     # the nearest candidate whose gain is at least this share of the best
    view_radius_cells: float = 3.0   # success radius of a view goal (a frontier goal's is 0.5 m)
    # issue 40 (``explore/reachable_unknown.py``): the map-wide stop check and a room's mouth goal
    stop_map_check: bool = True      # before "done": drive to never-observed space a reachable pose sees
                                     # (the last fallback), else end "unexplored space left"
    mouth_goals: bool = True         # before a room closes: such space whose mouth touches the room
    stop_min_cells: int = 200        # ... counted from this many cells, and this many seen by the scan (0.5 m2)
    stop_sight_cells: int = 20       # ... mouths within this many cells (1 m) of a reachable pose, round no wall

    def __post_init__(self):
        config_rules.check("policy", self)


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


class RoomPolicy:
    """The paper's active room segmentation policy for one episode (implements GoalSelector)."""

    def __init__(self, start_rc: Sequence[float], shape: tuple[int, int],
                 params: fr.FrontierParams = fr.FrontierParams(), rules: PolicyParams = PolicyParams(),
                 passages: PassageParams | None = None, reach_inflate_cells: int = 2,
                 view_range_cells: float = 60.0, extent: tuple[int, int] | None = None):
        self.topo = TopologyMap(start_rc)
        # the planner's tightest obstacle inflation (``NavParams``): the cells it can drive to
        self.reach_inflate_cells = int(reach_inflate_cells)
        self.view_range_cells = float(view_range_cells)   # the depth sensor's range (``Config.sensor_range_cells``)
        self._views: dict[int, int] = {}          # node -> view goals issued in it (:meth:`_view_goal`)
        # (rows, cols) of the map inside the grid, which a batch pads with unknown cells: a view goal
        # looks no further, so that it is the same whatever the batch (None: the whole grid)
        self.extent = tuple(shape) if extent is None else (int(extent[0]), int(extent[1]))
        self.params = params
        self.rules = rules
        # the online passage split (``room_split.split_current``): with ``passages.enabled`` and ``.online``
        self.passages = passages if passages is not None and passages.enabled and passages.online else None
        self.refused_passages: list[np.ndarray] = []   # midpoints of passages a loop undid: not cut again
        self._split_tried: dict[int, int] = {}          # node -> its region's cells at the last split try
        self._split_memo: dict = {}   # candidate cuts' side radii by window (``passages._local_radii``)
        self.blacklist = np.zeros(shape, bool)   # cells around frontier goals already tried
        self.max_escapes = rules.max_escapes
        self.min_progress_cells = rules.min_progress_cells
        self.min_room_cells = rules.min_room_cells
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
                                                sight_cells=rules.stop_sight_cells, min_cells=rules.stop_min_cells,
                                                range_cells=self.view_range_cells, n_rays=rules.view_rays,
                                                tried_radius=params.blacklist_radius)

    def walls(self, ctx: ScanContext) -> np.ndarray:
        w = self.topo.door_walls(ctx.free.shape, self.params.door_thickness)
        for d in ctx.new_doors:
            draw_segment(w, d.ends[0], d.ends[1], self.params.door_thickness)
        return w

    def select(self, ctx, region, frontier, dist, recompute) -> Goal:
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
        resume = self._resumed_route(ctx.robot_rc)
        if resume is not None and res.escaped and not res.merged and topo.current == resume.node:
            return self._issue(resume, ctx.robot_rc)
        if (res.merged or res.rejected) and recompute is not None:
            # walls moved (a loop opened one; a door the map did not keep is no wall: drawn, it had
            # cut this scan's region short and hidden the frontier behind it): the frontier and the
            # distances come from the region with the kept doors only
            region, frontier, dist = recompute(topo.door_walls(ctx.free.shape, self.params.door_thickness),
                                               distances=True)
        if not res.escaped and recompute is not None and self._split_online(ctx):
            # the room turned out to be rooms: this one is the robot's part, the others wait behind passages
            region, frontier, dist = recompute(topo.door_walls(ctx.free.shape, self.params.door_thickness),
                                               distances=True)

        @functools.cache
        def grids():  # the known doors' walls and the wavefront's blocked cells, once per select
            walls = topo.door_walls(ctx.free.shape, self.params.door_thickness)
            return walls, fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored, walls,
                                              self.params.inflate_cells)[1]

        @functools.cache
        def scan_walls():  # the known doors' walls and this scan's new doors', once per select
            return self.walls(ctx)

        seen = None
        if self.rules.skip_seen_rooms and recompute is not None:
            seen = lambda node: self._seen_from_outside(node, *grids(), ctx.explored, recompute)  # noqa: E731
        if res.escaped:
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
        else:
            self._escapes = 0
        goal_rc, viewing = None, False
        approaching, self._approaching = self._approaching, False
        if not res.escaped:
            robot = np.asarray(ctx.robot_rc, np.float64)
            missed = self._missed
            unmoved = self._issued_rc is not None and np.hypot(*(robot - self._issued_rc)) < 0.5
            if self._judge_missed(dist, region) and unmoved and not approaching and self.rules.approach_unreachable:
                # dropped without a single move: the planner found no path to it
                goal_rc = self._approach(ctx.obstacle, grids()[0], missed, robot)
                self._approaching = goal_rc is not None
            if goal_rc is None:
                goal_rc = self._frontier_goal(frontier, dist, robot)
            if goal_rc is None:
                # the rim must not run out through a door: this scan's new doors block too
                blocked = grids()[1] | scan_walls()
                goal_rc, dist = fr.rim_goal(region, blocked, ctx.explored, dist,
                                            lambda m, d: self._frontier_goal(m, d, robot), self.params)
            if goal_rc is None and self.rules.view_goals:
                goal_rc = self._view_goal(ctx.obstacle, scan_walls(), ctx.explored, region, robot)
                viewing = goal_rc is not None
            if goal_rc is None and self.rules.mouth_goals:   # issue 40 item 2: an exit seen as a sliver
                goal_rc = self.stop.mouth_goal(ctx.explored, ctx.obstacle, robot, region, scan_walls())
                viewing = goal_rc is not None
        goal = decide(topo, res, goal_rc, np.asarray(ctx.robot_rc, np.float64), seen, self.rules.next_room_order)
        if viewing and goal.kind == GoalKind.FRONTIER:
            goal = dataclasses.replace(goal, radius_cells=self.rules.view_radius_cells)
        if goal.kind == GoalKind.DONE and recompute is not None:
            goal = self._stop_check(ctx, *grids(), recompute)
        if goal.kind == GoalKind.DONE and self.rules.stop_map_check:   # issue 40: the last fallback
            pose = self.stop.goal(ctx.explored, ctx.obstacle, ctx.robot_rc)
            if pose is not None:
                goal = Goal(GoalKind.FRONTIER, pose, node=topo.current, radius_cells=self.rules.view_radius_cells)
        if goal.kind == GoalKind.FRONTIER:
            self._goal_dist = float(dist[int(goal.target_rc[0]), int(goal.target_rc[1])])
        return self._issue(goal, ctx.robot_rc)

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
                                         ctx.robot_rc, p, self.params.door_thickness, self.refused_passages,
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

    def _seen_from_outside(self, node: int, walls: np.ndarray, blocked: np.ndarray, explored: np.ndarray,
                           recompute, store: bool = True, leftovers: bool = True) -> bool:
        """Whether room ``node`` needs no (further) visit: the bounded wavefront from each of its
        anchors (the seed: the start, or the entry waypoint it was created from; and, with
        ``policy.seen_from_anchors``, the waypoints of its doors) on this scan's map, every known door
        a wall, leaves no frontier cluster or leftover group, i.e. the robot already saw the whole
        room, e.g. through its door. Adds those views to the room's region (``store``). Why: the paper
        drives into every room (and back into one left through an undetected door) even when nothing
        is left to see there. Every anchor: a seed can lie in another room (the start room's door is
        found only after the robot left it), and a room judged on that room's view was given up with
        its own frontier unseen.

        Two kinds of view are judged but not stored as the room's:

        - under ``min_room_cells`` (the entry waypoint boxed in by furniture and door lines, or the
          sliver of a room the map hardly knows yet): visited only when its rim holds a frontier
          cluster, blacklist not applied (a goal tried near the door from outside must not hide
          the room); a ragged pocket edge alone is not worth the trip;
        - holding another room's anchor (the wave ran on through an undetected door, or a loop):
          nothing left to see in the whole means nothing left in the room; a visit's update sorts
          the doors out.

        The stored regions of other rooms are no guard: they were grown scan by scan, some before
        the door between was found, so they overlap their neighbours; the output labels come from
        the final map and doors, not from them (measurements: docs/DECISIONS.md 6.5-6.9).

        ``walls`` bool[H, W]: every known door drawn as a wall; ``blocked`` bool[H, W]: the cells the
        wavefront may not enter (``frontiers.wavefront_inputs``); ``explored`` bool[H, W]: cells
        observed at all; ``leftovers``: leftover groups count as space left (False: only a frontier
        cluster does). When it says no, ``_unseen_anchor`` is the anchor whose view has space left."""
        topo = self.topo
        anchors = topo.anchors(node) if self.rules.seen_from_anchors else [topo.graph.nodes[node]["seed"]]
        judged = np.zeros(walls.shape, bool)
        keep = []
        for a in anchors:
            r, c = int(a[0]), int(a[1])
            if 0 <= r < judged.shape[0] and 0 <= c < judged.shape[1] and judged[r, c]:
                continue   # a view already judged
            region, frontier = recompute(walls, a)
            judged |= region
            verdict = self._view_seen(node, region, frontier, blocked, explored, leftovers)
            if not verdict:
                self._unseen_anchor = np.asarray(a, np.float64)
                return False
            if verdict == "store":
                keep.append(region)
        if store and keep:
            data = topo.graph.nodes[node]
            region = np.logical_or.reduce(keep)
            data["region"] = region.copy() if data["region"] is None else (data["region"] | region)
        return True

    def _view_seen(self, node: int, region, frontier, blocked, explored, leftovers: bool = True):
        """One view of room ``node`` (:meth:`_seen_from_outside`): False when it has space left to see,
        else "store" (the room's own view) or "judged" (small, or leaked into another room)."""
        topo = self.topo
        small = region.sum() < self.min_room_cells
        # the room's open rim (its frontier, and cells seen but never carved free: sparse depth points
        # far through a door) may hide a frontier, e.g. an undetected exit; only rim cells with unseen
        # space behind count (``frontiers.hiding_rim``, as for ``rim_goal``), not a strip of floor seen
        # as points against a wall
        rim = fr.hiding_rim(region, blocked, explored, self.params) | frontier
        if small:
            return False if fr.cluster_frontiers(rim, self.params) else "judged"
        clusters = fr.cluster_frontiers(rim, self.params, ignore=self.blacklist)
        if clusters or (leftovers and fr.leftover_groups(rim, clusters, self.params, ignore=self.blacklist)):
            return False
        if any(in_region(region, a) for n in topo.graph.nodes if n != node for a in topo.anchors(n)):
            return "judged"   # leaked: judged whole, not stored
        return "store"

    def _stop_check(self, ctx: ScanContext, walls: np.ndarray, blocked: np.ndarray, recompute) -> Goal:
        """Every node is explored: DONE only if no room has space left to see behind its doors: each
        room judged as from outside (:meth:`_seen_from_outside`, on this scan's map, every known door
        a wall), where only a frontier cluster counts, not a leftover group (the few cells of frontier
        the robot's scans beside them could not clear; docs/DECISIONS.md 6.11). Why:
        "explored" also means given up (a route the robot could not drive, a missed escape), or
        judged on a view that was not the room's; the episode then said "all rooms explored" with
        rooms behind detected doors never entered. With ``policy.stop_check`` such a
        room is reopened and visited again, each at most ``max_reopen`` times (so every episode
        ends); the rooms still left go to ``self.left`` (with why), which ``rooms_left`` reports and
        which makes the episode's termination "rooms left". Without it (the paper's stop) they are
        only reported."""
        topo = self.topo
        flagged: dict[int, np.ndarray] = {}
        for n in sorted(topo.graph.nodes):
            if self._seen_from_outside(n, walls, blocked, ctx.explored, recompute, store=False, leftovers=False):
                self.given_up.pop(n, None)   # its whole area observed after all
            else:
                flagged[n] = self._unseen_anchor
        self.left = {}
        reopen = []
        for n in flagged:
            if self.rules.stop_check and self.reopened.get(n, 0) < self.rules.max_reopen:
                reopen.append(n)
            elif not self.rules.stop_check:
                self.left[n] = self.given_up.get(n, "space left behind its doors (policy.stop_check off)")
            else:
                self.left[n] = self.given_up.get(n, "space left after a revisit")
        if not reopen:
            return Goal(GoalKind.DONE)
        for n in reopen:
            self.reopened[n] = self.reopened.get(n, 0) + 1
            topo.reopen(n)
        robot = np.asarray(ctx.robot_rc, np.float64)
        nxt = topo.next_room(robot, order=self.rules.next_room_order)
        if nxt is None:   # no route (the robot's own room, or one no door route reaches): the nearest view
            i = int(np.argmin([np.sum((flagged[n] - robot) ** 2) for n in reopen]))
            nxt = (reopen[i], [flagged[reopen[i]]])
        node, wps = nxt
        topo.enter(node)
        return Goal(GoalKind.NEXT_ROOM, np.asarray(wps[-1], np.float64), tuple(wps), node=node)

    def rooms_left(self) -> list[dict]:
        """The rooms this episode leaves unfinished, for its metrics: each ``{"node", "reason",
        "doors"}`` (``doors``: ids into ``topo.doors`` of the doors into the room). After a stop check
        (an episode that ended "done"): the rooms it left (:meth:`_stop_check`); otherwise (step
        budget, stuck) also every node not explored ("not visited", "exploring") and every room given
        up unfinished ("unreachable": never reached; "could not get back")."""
        topo = self.topo
        out = []
        for n in sorted(topo.graph.nodes):
            status = topo.status(n)
            if n in self.left:
                reason = self.left[n]
            elif status == UNEXPLORED:
                reason = "not visited"
            elif status == EXPLORING:
                reason = "exploring"
            elif n in self.given_up:
                reason = self.given_up[n]
            else:
                continue
            doors = sorted({int(k) for _, _, k in topo.graph.in_edges(n, keys=True)})
            out.append(dict(node=int(n), reason=reason, doors=doors))
        return out

    def _judge_missed(self, dist, region) -> bool:
        """A frontier goal missed in its step budget is dropped (blacklisted) unless the robot got at
        least ``min_progress_cells`` closer to it (geodesically, ``frontiers.goal_distance`` on this
        scan's ``dist`` and ``region``, so a rim goal counts too): a far goal takes several budgets, but
        one the robot cannot approach (blocked on its map, or a frontier no path reaches) would
        otherwise be chosen again and again, the cluster's goal cell moving a little each time. Whether it
        dropped one."""
        if self._missed is None:
            return False
        g, self._missed = self._missed, None
        progress = self._goal_dist - fr.goal_distance(dist, region, g)
        if not progress >= self.min_progress_cells:   # inf - inf is nan: no progress either
            fr.blacklist_disk(self.blacklist, g, self.params.blacklist_radius)
            return True
        return False

    def _reachable(self, obstacle: np.ndarray, walls: np.ndarray, robot: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray) -> np.ndarray | None:
        """bool[h, w] on the window ``[lo, hi)``: the cells 8-connected to the robot's cell there, with
        ``obstacle`` bool[H, W] grown by the planner's tightest inflation and ``walls`` bool[H, W] (the
        known doors) blocked (a frontier goal's path stays in its room); None when the robot's cell is
        blocked all round."""
        win = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        walls = walls[win]
        trav = ~dilate_square(obstacle[win], self.reach_inflate_cells) & ~walls
        r, c = (np.asarray(robot, int) - lo).tolist()
        trav[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] |= ~walls[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
        lab, _ = ndimage.label(trav, structure=np.ones((3, 3), bool))
        return None if lab[r, c] == 0 else lab == lab[r, c]

    def _view_goal(self, obstacle: np.ndarray, walls: np.ndarray, explored: np.ndarray, region: np.ndarray,
                   robot: np.ndarray) -> np.ndarray | None:
        """float[2] the room's last look (``views.view_goal``): the reachable cell, off the blacklist,
        from which a scan would see at least ``view_min_cells`` never-observed cells of the room, at
        most ``view_max_per_room`` times a room; None otherwise. Why: a pocket behind furniture open
        only through a gap narrower than the robot has no frontier the wavefront reaches, yet a scan
        from the right cell sees through the gap. ``walls``: the known doors and this scan's."""
        node, r = self.topo.current, self.rules
        if self._views.get(node, 0) >= r.view_max_per_room or not region.any():
            return None
        on_map = (slice(0, self.extent[0]), slice(0, self.extent[1]))
        obstacle, walls, explored, region = obstacle[on_map], walls[on_map], explored[on_map], region[on_map]
        rc = grid_cells(region)
        reach_pad = int(np.ceil(self.view_range_cells)) + r.view_spacing_cells
        lo = np.maximum(np.minimum(rc.min(0), np.asarray(robot, int)) - reach_pad, 0)
        hi = np.minimum(np.maximum(rc.max(0), np.asarray(robot, int)) + reach_pad + 1, region.shape)
        part = self._reachable(obstacle, walls, robot, lo, hi)
        if part is None:
            return None
        reach = np.zeros(region.shape, bool)
        reach[lo[0]:hi[0], lo[1]:hi[1]] = part
        # the view stands in the room's region (seen free): the reach alone runs on through unknown cells
        reach &= region & ~self.blacklist[on_map]
        got = views.view_goal(region, obstacle | walls, explored, reach, robot, min_cells=r.view_min_cells,
                              range_cells=self.view_range_cells, n_rays=r.view_rays,
                              spacing=r.view_spacing_cells, pad=reach_pad,
                              near_share=r.view_near_share, max_cells=r.view_max_pocket_cells)
        if got is None:
            return None
        self._views[node] = self._views.get(node, 0) + 1
        return got[0]

    def _approach(self, obstacle: np.ndarray, walls: np.ndarray, target: np.ndarray, robot: np.ndarray,
                  margin: int = 40) -> np.ndarray | None:
        """float[2] the cell nearest ``target`` (a frontier goal the planner found no path to: the robot
        did not move) among those the robot can drive to in its room, or None when none is at least
        ``blacklist_radius`` cells nearer ``target`` than the robot. Why: the host's wavefront inflates
        obstacles by ``frontier.inflate_cells`` (one cell), the planner by the robot's radius, so a
        frontier seen through a gap the robot does not fit through is chosen and then dropped
        untried; seen from the gap, the space behind it often is observed whole. Reachable:
        8-connected to the robot's cell on a window around both (``margin`` cells beyond their box),
        ``obstacle`` bool[H, W] grown by the planner's tightest inflation, ``walls`` bool[H, W] (the
        known doors) blocked: a frontier goal's path stays in its room."""
        shape = obstacle.shape
        lo = np.maximum(np.floor(np.minimum(robot, target)).astype(int) - margin, 0)
        hi = np.minimum(np.ceil(np.maximum(robot, target)).astype(int) + margin + 1, shape)
        reach = self._reachable(obstacle, walls, robot, lo, hi)
        if reach is None:
            return None
        cells = grid_cells(reach)
        d = np.hypot(*(cells + lo - target).T)
        i = int(np.argmin(d))
        if d[i] > np.hypot(*(robot - target)) - self.params.blacklist_radius:
            return None
        return (cells[i] + lo).astype(np.float64) + 0.5

    def _frontier_goal(self, frontier, dist, robot_rc, tries: int = 4):
        """The best frontier goal not already within ``blacklist_radius`` of the robot: the robot has
        just scanned from here, so a frontier that close is one this spot cannot clear (occluded);
        driving zero steps and scanning again would only spend a scan's 12 turns before
        :meth:`report` blacklists it anyway."""
        for _ in range(tries):
            goal_rc = fr.frontier_goal(frontier, dist, self.params, ignore=self.blacklist)
            if goal_rc is None or np.hypot(*(goal_rc - robot_rc)) > self.params.blacklist_radius:
                return goal_rc
            fr.blacklist_disk(self.blacklist, goal_rc, self.params.blacklist_radius)
        return fr.frontier_goal(frontier, dist, self.params, ignore=self.blacklist)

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
            fr.blacklist_disk(self.blacklist, goal.target_rc, self.params.blacklist_radius)
        else:
            self._missed = np.asarray(goal.target_rc, np.float64)
