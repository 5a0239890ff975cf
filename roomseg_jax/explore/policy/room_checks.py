"""What the room policy checks before it leaves rooms behind (paper Sec. III-D, rules 3 and 4, and
this project's additions): whether a room is already seen whole from outside (it is then marked
explored, not visited), the stop check before "done" (a room with unobserved space behind its
doors is reopened), and the rooms an episode leaves unfinished.

:class:`RoomChecks` is a part of :class:`room_policy.RoomPolicy` and reads its state: ``topo``,
``frontier_params``, ``policy_params``, ``blacklist``, ``min_room_cells``, ``given_up``,
``reopened``, ``left``.
"""

from __future__ import annotations

import numpy as np

from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.rooms.topology import EXPLORING, UNEXPLORED, in_region
from roomseg_jax.explore.types import Goal, GoalKind, ScanContext


class RoomChecks:
    """Rooms judged from outside, the stop check and the rooms left (a part of ``RoomPolicy``)."""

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
        anchors = topo.anchors(node) if self.policy_params.seen_from_anchors else [topo.graph.nodes[node]["seed"]]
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
        rim = fr.hiding_rim(region, blocked, explored, self.frontier_params) | frontier
        if small:
            return False if fr.cluster_frontiers(rim, self.frontier_params) else "judged"
        clusters = fr.cluster_frontiers(rim, self.frontier_params, ignore=self.blacklist)
        if clusters or (leftovers and fr.leftover_groups(rim, clusters, self.frontier_params, ignore=self.blacklist)):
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
            if self.policy_params.stop_check and self.reopened.get(n, 0) < self.policy_params.max_reopen:
                reopen.append(n)
            elif not self.policy_params.stop_check:
                self.left[n] = self.given_up.get(n, "space left behind its doors (policy.stop_check off)")
            else:
                self.left[n] = self.given_up.get(n, "space left after a revisit")
        if not reopen:
            return Goal(GoalKind.DONE)
        for n in reopen:
            self.reopened[n] = self.reopened.get(n, 0) + 1
            topo.reopen(n)
        robot = np.asarray(ctx.robot_rc, np.float64)
        nxt = topo.next_room(robot, order=self.policy_params.next_room_order)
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
