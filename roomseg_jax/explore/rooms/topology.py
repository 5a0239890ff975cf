"""The topology map of paper Sec. III-C: rooms are nodes, doors are pairs of directed edges.

Node attributes: ``status`` (``UNEXPLORED`` / ``EXPLORING`` / ``EXPLORED``), ``seed`` (a cell known to
lie in the room: the start pose or the entry waypoint it was created from), ``region`` (the room's
Map Close List, bool[H, W], or None until the room is visited). Each door ``d`` adds two edges
``u -> v`` and ``v -> u`` with key ``d``; an edge holds the waypoint on its *target* side, so the
entry waypoints of room ``v`` are the waypoints of the edges into ``v``.

Geometry is in cells, ``(row, col)`` float; metres only in :meth:`TopologyMap.to_json`.

Differences from the authors' released code (hop counts, node 0 never chosen; docs/DECISIONS.md 6.1): any node, node 0
included, can be the next room; the next room is the one with the least metric path length along
the doors' waypoints (Dijkstra over the edges), not the fewest hops; doors whose two waypoints fall
in the same region are rejected instead of creating a phantom room.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import networkx as nx
import numpy as np

from roomseg_jax.config.policy import NEXT_ROOM_ORDERS  # the one list: the tree checks it without jax
from roomseg_jax.explore.types import Door
from roomseg_jax.morphology import draw_segment

UNEXPLORED, EXPLORING, EXPLORED = "unexplored", "exploring", "explored"


@dataclasses.dataclass
class UpdateResult:
    """What one :meth:`TopologyMap.update` did (all ids are node ids, doors are door ids)."""

    escaped: bool = False          # the robot is outside the exploring room (paper: "escape")
    robot_node: int = -1           # the node the robot's region belongs to
    merged: list = dataclasses.field(default_factory=list)    # nodes merged into robot_node (loops)
    added: list = dataclasses.field(default_factory=list)     # new doors kept
    rejected: list = dataclasses.field(default_factory=list)  # indices into new_doors dropped


def in_region(region: np.ndarray, rc: np.ndarray, radius: int = 1) -> bool:
    """True if any cell within ``radius`` cells (Chebyshev) of ``rc`` is in ``region`` bool[H, W]."""
    h, w = region.shape
    r, c = int(math.floor(rc[0])), int(math.floor(rc[1]))
    r0, r1, c0, c1 = max(r - radius, 0), min(r + radius + 1, h), max(c - radius, 0), min(c + radius + 1, w)
    return bool(r0 < r1 and c0 < c1 and region[r0:r1, c0:c1].any())


TOUR_EXACT = 9   # Held-Karp over 2^n subsets: a few ms in NumPy for 9 rooms


def shortest_open_tour(start_cost: np.ndarray, between: np.ndarray) -> int:
    """Index of the first stop of the shortest open tour that starts outside the stops and visits each.

    ``start_cost`` float[n]: cost of the first leg to each stop; ``between`` float[n, n]: cost from
    stop i to stop j (``inf``: no route). Held-Karp dynamic programme over subsets, backwards:
    ``rest[mask, j]`` is the least cost of visiting the stops in ``mask`` starting at stop j. Ties go
    to the cheapest first leg, then the lower index; if no tour visits every stop, the cheapest first leg."""
    n = len(start_cost)
    rest = np.full((1 << n, n), np.inf)
    for j in range(n):
        rest[1 << j, j] = 0.0
    for mask in range(1, 1 << n):
        for j in range(n):
            if (mask >> j) & 1 and mask != 1 << j:   # rest[mask ^ bit j, k] is inf for k outside it
                rest[mask, j] = np.min(between[j] + rest[mask ^ (1 << j)])
    total = start_cost + rest[-1]
    if not np.isfinite(total).any():
        total = start_cost
    return int(np.lexsort((np.arange(n), start_cost, total))[0])


class TopologyMap:
    """Rooms and doors of one episode (host side, one per episode)."""

    def __init__(self, start_rc: Sequence[float]):
        self.graph = nx.MultiDiGraph()
        self.doors: dict[int, Door] = {}
        self._next_node = 0
        self._next_door = 0
        self._walls: tuple | None = None   # (key, mask) of the last ``door_walls`` drawing
        # ``emit(kind, **fields)``: the runner's event log (``run.bookkeeping.EpisodeEvents``); observation only
        self.emit: Callable[..., None] = lambda kind, **fields: None
        self.current = self.add_node(np.asarray(start_rc, np.float64), EXPLORING)

    # ----------------------------------------------------------------------------- queries
    def status(self, node: int) -> str:
        return self.graph.nodes[node]["status"]

    def entries(self, node: int) -> list[tuple[int, np.ndarray]]:
        """``(door id, waypoint)`` of every door into ``node`` (its entry waypoints)."""
        return [(k, d["waypoint"]) for _, _, k, d in self.graph.in_edges(node, keys=True, data=True)]

    def anchors(self, node: int) -> list[np.ndarray]:
        """Cells known to lie in ``node``: its seed and its entry waypoints."""
        return [self.graph.nodes[node]["seed"]] + [w for _, w in self.entries(node)]

    def nodes_with(self, status: str) -> list[int]:
        return [n for n, s in self.graph.nodes(data="status") if s == status]

    def all_explored(self) -> bool:
        return all(s == EXPLORED for _, s in self.graph.nodes(data="status"))

    def door_walls(self, shape: tuple[int, int], thickness: int,
                   kinds: Sequence[str] = ("door", "passage")) -> np.ndarray:
        """bool[H, W]: every known door (of ``kinds``: a door frame, a passage) drawn as a virtual
        wall ``thickness`` cells thick (Sec. III-B)."""
        # one select asks for the same walls several times, and doors change only on some scans:
        # the last drawing is kept, keyed by what it was drawn from, and a copy returned (callers draw on it)
        key = (tuple(shape), thickness, tuple(kinds),
               tuple((k, d.kind, np.asarray(d.ends).tobytes()) for k, d in self.doors.items()))
        if self._walls is None or self._walls[0] != key:
            mask = np.zeros(shape, bool)
            for d in self.doors.values():
                if d.kind in kinds:
                    draw_segment(mask, d.ends[0], d.ends[1], thickness)
            self._walls = (key, mask)
        return self._walls[1].copy()

    # ----------------------------------------------------------------------------- updates
    def add_node(self, seed: np.ndarray, status: str) -> int:
        """A new room node (id returned) seeded at ``seed`` (row, col) cells, with ``status``; public
        for the passage split (``room_split`` adds the parts of a room it cuts)."""
        n = self._next_node
        self._next_node += 1
        self.graph.add_node(n, status=status, seed=np.asarray(seed, np.float64), region=None)
        return n

    def connect(self, door: Door, inner: int, inner_side: int, outer: int) -> int:
        """Adds ``door`` between ``inner`` (waypoint ``inner_side``) and ``outer``; returns its id."""
        k = self._next_door
        self._next_door += 1
        self.doors[k] = door
        w_in, w_out = door.waypoints[inner_side], door.waypoints[1 - inner_side]
        self.graph.add_edge(inner, outer, key=k, waypoint=np.asarray(w_out, np.float64))
        self.graph.add_edge(outer, inner, key=k, waypoint=np.asarray(w_in, np.float64))
        self.emit("door_found" if door.kind == "door" else "passage_cut", door=k, rc=door.mid,
                  detail=dict(rooms=[inner, outer], width_m=round(float(door.width_m), 3)))
        return k

    def merge(self, keep: int, drop: int) -> None:
        """Node merging (Sec. III-C-2, loop): moves ``drop``'s doors to ``keep``; doors between the two
        are removed (they do not separate rooms)."""
        g = self.graph
        for u, v, k, d in list(g.in_edges(drop, keys=True, data=True)) + list(g.out_edges(drop, keys=True, data=True)):
            other = u if v == drop else v
            if other in (keep, drop):
                self.doors.pop(k, None)
                continue
            if v == drop:
                g.add_edge(u, keep, key=k, **d)
            else:
                g.add_edge(keep, v, key=k, **d)
        a, b = g.nodes[keep], g.nodes[drop]
        if b["region"] is not None:
            a["region"] = b["region"] if a["region"] is None else (a["region"] | b["region"])
        g.remove_node(drop)
        if self.current == drop:
            self.current = keep

    def update(self, region: np.ndarray, new_doors: Sequence[Door], robot_rc: Sequence[float],
               region_of: Callable[[], np.ndarray] | None = None) -> UpdateResult:
        """One topology update after a scan (Sec. III-C-1 and -2).

        ``region`` bool[H, W]: the cells the bounded wavefront reached from the robot with every known
        door *and* every door in ``new_doors`` drawn as a wall. ``region_of``, if given, recomputes
        that region after merges removed doors (a loop opens the wall between two nodes).

        Order: (1) loop check: unexplored nodes with an anchor in the region are the robot's room and
        are merged into it; (2) escape check: if the exploring node has anchors and none is in the
        region, the robot stands in another node (the one whose anchor is in the region); (3) new
        doors: the side in the region belongs to the robot's node, the other side becomes a new
        unexplored node; a door with both or neither side in the region is rejected. A robot whose
        region holds no node's anchor (it crossed a door seen from too far to be kept) stands in a
        new unexplored node seeded at ``robot_rc``.
        """
        res = UpdateResult()
        cur = self.current
        for _ in range(4):  # merges can open walls; a few rounds reach a fixed point
            inside = [n for n in self.graph.nodes if any(in_region(region, a) for a in self.anchors(n))]
            cur_in = cur in inside
            if cur_in:
                robot = cur
            else:
                # escape: prefer a non-explored node; explored rooms are never merged into others
                cands = [n for n in inside if self.status(n) != EXPLORED] or inside
                robot = cands[0] if cands else self.add_node(np.asarray(robot_rc, np.float64), UNEXPLORED)
            loops = [n for n in inside if n != robot and self.status(n) == UNEXPLORED]
            for n in loops:
                self.merge(robot, n)
                res.merged.append(n)
            if not loops or region_of is None:
                break
            region = region_of()
        cur = self.current
        res.escaped = robot != cur
        res.robot_node = robot
        if res.escaped and self.graph.nodes[cur]["region"] is not None:
            # the region holds none of cur's anchors, so it is not cur's room: cur's stored region
            # had grown into it through a door not yet detected, and would later be cut out of this
            # room as an explored room's (below), rejecting this room's own doors
            self.graph.nodes[cur]["region"] = self.graph.nodes[cur]["region"] & ~region
        # explored rooms reached through an undetected door are not part of this room
        for n in self.graph.nodes:
            rn = self.graph.nodes[n]["region"]
            if n != robot and self.status(n) == EXPLORED and rn is not None:
                region = region & ~rn
        for i, door in enumerate(new_doors):
            side = [in_region(region, w) for w in door.waypoints]
            if side[0] == side[1]:
                res.rejected.append(i)
                continue
            inner_side = 0 if side[0] else 1
            outer = self.add_node(door.waypoints[1 - inner_side], UNEXPLORED)
            res.added.append(self.connect(door, robot, inner_side, outer))
        node = self.graph.nodes[robot]
        node["region"] = region.copy() if node["region"] is None else (node["region"] | region)
        return res

    def set_explored(self, node: int) -> None:
        if self.status(node) != EXPLORED:
            self.emit("room_closed", room=node)
        self.graph.nodes[node]["status"] = EXPLORED

    def reopen(self, node: int) -> None:
        """Makes an explored ``node`` unexplored again: a room to visit (again), e.g. one given up, or
        judged on a view that was not its own, that still has unobserved space behind its doors."""
        self.graph.nodes[node]["status"] = UNEXPLORED

    def enter(self, node: int) -> None:
        """Makes ``node`` the exploring room (the previous exploring room must be explored already)."""
        self.graph.nodes[node]["status"] = EXPLORING
        self.current = node
        self.emit("room_entered", room=node, rc=self.graph.nodes[node]["seed"])

    # ----------------------------------------------------------------------------- next room
    def route_lengths(self, robot_rc: np.ndarray, start: int | None = None) -> dict[int, tuple[float, list]]:
        """Metric path length (cells) from the robot to every other node along door waypoints.

        Dijkstra over the directed edges: leaving ``start`` through edge e costs |robot - w(e)|, then
        each further edge e' costs |w(e) - w(e')|. Returns ``{node: (length, [waypoints...])}``.
        """
        start = self.current if start is None else start
        aux = nx.DiGraph()
        g = self.graph
        for u, v, k, d in g.out_edges(start, keys=True, data=True):
            aux.add_edge("robot", (u, v, k), weight=float(np.linalg.norm(d["waypoint"] - robot_rc)))
        for u, v, k, d in g.edges(keys=True, data=True):
            for _, z, k2, d2 in g.out_edges(v, keys=True, data=True):
                if k2 != k:
                    aux.add_edge((u, v, k), (v, z, k2), weight=float(np.linalg.norm(d2["waypoint"] - d["waypoint"])))
        if "robot" not in aux:
            return {}
        dist, paths = nx.single_source_dijkstra(aux, "robot", weight="weight")
        best: dict[int, tuple[float, list]] = {}
        for e, length in dist.items():
            if e == "robot":
                continue
            target = e[1]
            if target != start and (target not in best or length < best[target][0]):
                best[target] = (length, [g.edges[p]["waypoint"] for p in paths[e][1:]])
        return best

    def next_room(self, robot_rc: np.ndarray, start: int | None = None,
                  order: str = "nearest") -> tuple[int, list] | None:
        """The next unexplored node to visit, with its waypoint chain; None if none.

        ``order="nearest"`` (paper Sec. III-D): the node with the least route length. ``"tour"``: the
        first node of the shortest open tour from the robot through every unexplored node it can
        reach (route lengths between nodes from each one's entry waypoint; exact up to
        ``TOUR_EXACT`` nodes, the nearest rule beyond): greedy nearest leaves a room beside the
        path behind and drives back for it at the end."""
        if order not in NEXT_ROOM_ORDERS:
            raise ValueError(f"order must be one of {NEXT_ROOM_ORDERS}, got {order!r}")
        routes = self.route_lengths(np.asarray(robot_rc, np.float64), start)
        cands = sorted((n, length, wps) for n, (length, wps) in routes.items() if self.status(n) == UNEXPLORED)
        if not cands:
            return None
        first = min(range(len(cands)), key=lambda i: (cands[i][1], cands[i][0]))
        if order == "tour" and 2 < len(cands) <= TOUR_EXACT:
            nodes = [n for n, _, _ in cands]
            between = np.full((len(nodes), len(nodes)), np.inf)
            for i, (n, _, wps) in enumerate(cands):
                onward = self.route_lengths(np.asarray(wps[-1], np.float64), n)
                for j, m in enumerate(nodes):
                    if m in onward:
                        between[i, j] = onward[m][0]
            first = shortest_open_tour(np.array([c[1] for c in cands]), between)
        n, _, wps = cands[first]
        return n, wps

    # ----------------------------------------------------------------------------- output
    def to_json(self, to_xy: Callable[[np.ndarray], list]) -> dict:
        """Node-link JSON; ``to_xy`` maps a (row, col) cell point to map coordinates [x, y] in metres."""
        g = nx.MultiDiGraph()
        for n, d in self.graph.nodes(data=True):
            reg = d["region"]
            g.add_node(n, status=d["status"], seed=to_xy(d["seed"]),
                       region_cells=int(reg.sum()) if reg is not None else 0,
                       entries=[to_xy(w) for _, w in self.entries(n)])
        for u, v, k, d in self.graph.edges(keys=True, data=True):
            door = self.doors[k]
            g.add_edge(u, v, key=k, door=k, kind=door.kind, waypoint=to_xy(d["waypoint"]),
                       door_ends=[to_xy(e) for e in door.ends])
        return nx.node_link_data(g, edges="links")
