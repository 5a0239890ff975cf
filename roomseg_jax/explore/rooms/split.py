"""A room node split at its passages (issue 14): the topology side of ``passages``' cuts.

``passages`` says where a room's free space narrows between two wall ends (geometry only). This
module turns such cuts into topology: every part of a cut room is a node, every cut a
``kind="passage"`` edge with a waypoint on each side (a ``types.Door``, drawn as a virtual wall like
a door), and the room's door edges and seed go to the part they lie in (the node splits; its
region and edges are divided). It runs twice:

- online (:func:`split_current`, from ``policy.RoomPolicy.select`` after each scan's topology
  update): the room being explored, on the wall-only map as far as it is observed. The robot's part
  keeps the node and goes on being explored; every other part becomes an unexplored room, visited
  through its passage as a room behind a door is, so a region that turns out to be two rooms is
  explored as two. A narrowing against unobserved space is no passage: both ends of a cut must be
  observed walls and its line observed space. A cut that a loop undoes (the wavefront came round
  it, ``TopologyMap.update`` merged the parts back) is not made again there (``refused``).
- on the final map (``episode.finish``): the online cuts are merged back (:func:`merge_online`) and
  every door-bounded room of the final labels is cut with the whole room in view (:func:`split_rooms`;
  the parts keep the room's status), so the output's rooms are the final map's.

Geometry in cells, (row, col).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import ndimage

from roomseg_jax.explore.rooms.passages import Passage, PassageParams, segment_distance, split_region
from roomseg_jax.explore.rooms.topology import UNEXPLORED, TopologyMap
from roomseg_jax.explore.types import Door
from roomseg_jax.morphology import box, cells as grid_cells, draw_segment
from roomseg_jax.sim.scene import CELL_M

_EIGHT = np.ones((3, 3), bool)
FURNITURE_REACH = 40   # cells: furniture up to 4 m across is part of the room around it
_PART_RADIUS = 3       # cells: a waypoint or seed this near a part lies in it (door lines, furniture)
_ROBOT_CLEARANCE = 4   # cells: no cut is drawn this near the robot (it would stand in the wall)
_TALL_RADIUS = 2       # cells: a cut's end this near a ceiling-high point stands on such structure
                       # (the points of a thin height band scatter a cell about the wall's face)


def near_rooms(labels: np.ndarray, open_: np.ndarray, reach: float = FURNITURE_REACH) -> np.ndarray:
    """int32[H, W]: ``labels`` with each open unlabelled cell (furniture, the floor under it) within
    ``reach`` cells of a room given the nearest room's label. Computed on the rooms' bounding box
    and a ring wider than the reach: the same answer as on the whole map (every labelled cell lies
    inside), at a fraction of a big building's transform."""
    if not (labels > 0).any():
        return labels
    (r0, r1), (c0, c1) = box(labels > 0, int(np.ceil(reach)) + 2)
    sub, win = labels[r0:r1, c0:c1], open_[r0:r1, c0:c1]
    dist, (ri, ci) = ndimage.distance_transform_edt(sub == 0, return_indices=True)
    near = labels.copy()
    near[r0:r1, c0:c1] = np.where(win & (sub == 0) & (dist <= reach), sub[ri, ci], sub)
    return near


def part_at(parts: np.ndarray, rc: np.ndarray, radius: int = _PART_RADIUS) -> int:
    """The part of ``parts`` int32[H, W] at cell ``rc`` (row, col), else the nearest within
    ``radius`` cells (Chebyshev window, Euclidean nearest); 0: none."""
    h, w = parts.shape
    r, c = int(np.floor(rc[0])), int(np.floor(rc[1]))
    if 0 <= r < h and 0 <= c < w and parts[r, c] > 0:
        return int(parts[r, c])
    r0, r1, c0, c1 = max(r - radius, 0), min(r + radius + 1, h), max(c - radius, 0), min(c + radius + 1, w)
    if r0 >= r1 or c0 >= c1:
        return 0
    win = parts[r0:r1, c0:c1]
    cells = grid_cells(win > 0)
    if len(cells) == 0:
        return 0
    d = ((cells + [r0, c0] - [r, c]) ** 2).sum(1)
    i = int(np.argmin(d))
    return int(win[cells[i, 0], cells[i, 1]])


def _deepest(cells: np.ndarray) -> np.ndarray:
    """float[2]: the first cell farthest from the edge of ``cells`` bool[H, W] (cell centre), computed
    on its box with a ring of background (the same cell as on the whole map)."""
    (a0, a1), (b0, b1) = box(cells, 1)
    dt = ndimage.distance_transform_edt(cells[a0:a1, b0:b1])
    return np.array(np.unravel_index(int(np.argmax(dt)), dt.shape), np.float64) + [a0 + 0.5, b0 + 0.5]


def _waypoint(mid: np.ndarray, normal: np.ndarray, off: float, inside: np.ndarray) -> np.ndarray | None:
    """The first of mid + off x normal, shrunk by 0.9 up to 12 times, that lies in ``inside``."""
    h, w = inside.shape
    for _ in range(12):
        cand = mid + off * normal
        r, c = int(cand[0]), int(cand[1])
        if 0 <= r < h and 0 <= c < w and inside[r, c]:
            return cand
        off *= 0.9
    return None


def divide_node(topo: TopologyMap, node: int, parts: np.ndarray, cuts: Sequence[Passage], free: np.ndarray,
                keep: int, status: str) -> list[Door]:
    """Splits ``node`` of ``topo`` into the parts of ``parts`` int32[H, W] (1..N, 0: not the room's),
    cut by ``cuts`` (whole-map cells). Part ``keep`` stays ``node``; every other part with a ``free``
    cell becomes a new node of ``status`` seeded at its deepest free cell. Each door edge of ``node``
    goes to the part its waypoint on ``node``'s side lies in, the node's seed to ``keep``'s deepest
    free cell if it lay elsewhere, its stored region is cut to ``keep``; each cut with a part on both
    sides becomes a passage edge between them. Returns the passages added (a cut with one part on
    both sides adds none)."""
    g = topo.graph
    # each part's free cells, once, found on the parts' box (a ring of background kept, so that
    # _deepest sees what it sees on the whole map) instead of the building's whole map per part
    (r0, r1), (c0, c1) = box(parts > 0, 1) if parts.any() else ((0, parts.shape[0]), (0, parts.shape[1]))
    sub_parts, sub_free = parts[r0:r1, c0:c1], free[r0:r1, c0:c1]
    in_box = {j: (sub_parts == j) & sub_free for j in range(1, int(sub_parts.max(initial=0)) + 1)}
    deepest = {j: _deepest(c) + [r0, c0] for j, c in in_box.items() if c.any()}
    cells = {}
    for j, c in in_box.items():
        cells[j] = np.zeros(parts.shape, bool)
        cells[j][r0:r1, c0:c1] = c
    part_node = {keep: node}
    for j in cells:
        if j != keep and j in deepest:
            part_node[j] = topo.add_node(deepest[j], status)
    for u, _, k, d in list(g.in_edges(node, keys=True, data=True)):
        n = part_node.get(part_at(parts, d["waypoint"]), node)
        if n == node or u == n:
            continue
        back = dict(g.edges[node, u, k])   # the reverse edge holds the other room's waypoint
        g.remove_edge(u, node, k)
        g.remove_edge(node, u, k)
        g.add_edge(u, n, key=k, **d)
        g.add_edge(n, u, key=k, **back)
    data = g.nodes[node]
    if part_at(parts, data["seed"]) not in (keep, 0):
        data["seed"] = deepest.get(keep, data["seed"])
    if data["region"] is not None:
        data["region"] = data["region"] & (parts == keep)
    added = []
    for pas in cuts:
        mid = (pas.p + pas.q) / 2
        along = (pas.q - pas.p) / max(np.hypot(*(pas.q - pas.p)), 1e-9)
        normal = np.array([-along[1], along[0]])
        reach = float(np.clip(0.85 * np.hypot(*(pas.q - pas.p)), 8.0, 16.0))
        sides = []
        for sgn in (1.0, -1.0):
            for j, n in part_node.items():
                wp = _waypoint(mid, sgn * normal, reach, cells[j])
                if wp is not None:
                    sides.append((n, wp))
                    break
        if len(sides) != 2 or sides[0][0] == sides[1][0]:
            continue
        door = Door(pas.p, pas.q, np.stack([sides[0][1], sides[1][1]]), width_m=pas.width_m, score=1.0,
                    source="passage", kind="passage")
        topo.connect(door, sides[0][0], 0, sides[1][0])
        added.append(door)
    return added


def merge_claimless(topo: TopologyMap, labels: np.ndarray, node_of: dict[int, int]) -> list[int]:
    """Merges every node that claims no room of ``labels`` int32[H, W] (``final.final_labels``: each
    part its anchors lie in went to an earlier node) and whose anchors all lie in one room into that
    room's node ``node_of[label]``; returns the merged ids. Such a node holds no cell of its own (a
    door between it and the room separated nothing), but once the room is cut its anchors would
    claim parts of it first and join what the cut divides."""
    h, w = labels.shape
    merged = []
    for n in sorted(topo.graph.nodes):
        if topo.graph.nodes[n].get("label"):
            continue
        ks = {int(labels[int(a[0]), int(a[1])]) for a in topo.anchors(n)
              if 0 <= int(a[0]) < h and 0 <= int(a[1]) < w}
        ks.discard(0)
        if len(ks) == 1 and (k := ks.pop()) in node_of and node_of[k] != n:
            topo.merge(node_of[k], n)
            merged.append(n)
    return merged


def _near(mask: np.ndarray, end: np.ndarray, radius: int) -> bool:
    """Whether ``mask`` bool[H, W] holds a cell within ``radius`` cells (Chebyshev) of ``end``'s cell."""
    h, w = mask.shape
    r, c = int(np.floor(end[0])), int(np.floor(end[1]))
    return bool(mask[max(r - radius, 0):min(r + radius + 1, h), max(c - radius, 0):min(c + radius + 1, w)].any())


def _tall_ends(tall: np.ndarray | None, params: PassageParams):
    """``accept(passage)`` for cuts in ``tall``'s frame: both ends near ceiling-high structure (None
    where there is no such map or ``params.tall_ends`` is off: every cut)."""
    if tall is None or not params.tall_ends:
        return None
    return lambda pas: _near(tall, pas.p, _TALL_RADIUS) and _near(tall, pas.q, _TALL_RADIUS)


def split_rooms(topo: TopologyMap, labels: np.ndarray, open_: np.ndarray, free: np.ndarray,
                params: PassageParams = PassageParams(), tall: np.ndarray | None = None) -> list[Door]:
    """Splits the rooms of an episode's ``labels`` int32[H, W] (``final.final_labels`` of ``topo``)
    at their passages, found on ``open_`` bool[H, W] (observed and not a wall of the wall-only map:
    furniture does not narrow a room); each room's parts as :func:`divide_node` makes them (new
    parts take the room's status; the part holding the room's anchors keeps its node). Returns the
    passages added; relabel with ``final_labels`` afterwards (the passages are door walls now).
    ``tall`` bool[H, W] (the agent's ceiling-high points, ``sim.adapter``), if given: a cut counts
    only with both ends on such structure (``params.tall_ends``)."""
    node_of = {d.get("label"): n for n, d in topo.graph.nodes(data=True) if d.get("label")}
    merge_claimless(topo, labels, node_of)
    added = []
    # the open cells the labels leave out (furniture, unseen floor under it) go to the nearest room
    near = near_rooms(labels, open_)
    for k, node in sorted(node_of.items()):
        room = (near == k) & open_
        if room.sum() < 2 * params.min_area_m2 / CELL_M ** 2:
            continue
        (r0, r1), (c0, c1) = box(room, 2)
        parts, cuts = split_region(room[r0:r1, c0:c1], params,
                                   accept=_tall_ends(None if tall is None else tall[r0:r1, c0:c1], params))
        if parts.max() <= 1 or not cuts:
            continue
        full = np.zeros(labels.shape, np.int32)
        full[r0:r1, c0:c1] = parts
        off = np.array([r0, c0], np.float64)
        anchor_parts = [part_at(full, a, 0) for a in topo.anchors(node)]
        keep = next((p for p in anchor_parts if p > 0), 1)
        added += divide_node(topo, node, full, [c.shifted(off) for c in cuts], free, keep, topo.status(node))
    return added


def merge_online(topo: TopologyMap) -> list[int]:
    """Merges back the parts of every passage in ``topo`` (the online cuts: the final map's are not
    made yet) and returns the ids of the passages removed. An online cut was made on the map as far
    as it was seen, and served the exploration's order; the output's rooms are the final map's,
    cut with the whole of each door-bounded room in view (:func:`split_rooms`). Kept, an online cut
    also took that view away: a corridor cut between facing partition ends leaves each piece too
    little of its neighbours for the wall-gap rule to find the open bays' fronts."""
    removed = []
    for k in sorted(k for k, d in topo.doors.items() if d.kind == "passage"):
        if k not in topo.doors:
            continue
        nodes = sorted({n for u, v, kk in topo.graph.edges(keys=True) if kk == k for n in (u, v)})
        if len(nodes) == 2:
            topo.merge(nodes[0], nodes[1])   # the older node keeps its id, status and seed
        topo.doors.pop(k, None)
        removed.append(k)
    return removed


def _observed_wall_end(end: np.ndarray, wall: np.ndarray) -> bool:
    """Whether a cut's end cell lies on (within a cell of) an observed wall of the wall-only map."""
    return _near(wall, end, 1)


def split_current(topo: TopologyMap, open_: np.ndarray, wall: np.ndarray, explored: np.ndarray,
                  free: np.ndarray, robot_rc: np.ndarray, params: PassageParams, door_thickness: int,
                  refused: Sequence[np.ndarray] = (), memo: dict | None = None,
                  tall: np.ndarray | None = None) -> list[Door]:
    """The online split of the exploring room ``topo.current`` (module docstring); returns the
    passages added (none: the topology is untouched).

    The room: its stored region and the open cells (``open_`` bool[H, W]: observed, not a wall of the
    wall-only map ``wall`` bool[H, W]) joined to it within ``FURNITURE_REACH`` cells, known doors and
    the regions of explored rooms left out. A cut counts where both its ends are observed walls, every
    cell of its line off the walls is ``explored``, it keeps ``_ROBOT_CLEARANCE`` cells from the robot,
    and its midpoint is more than its width from every midpoint in ``refused`` (float[2] cells). The
    robot's part keeps the node; the other parts are new ``UNEXPLORED`` nodes. ``memo``: kept by the
    caller across the tries of one episode (``passages.split_region``); ``tall``: as in
    :func:`split_rooms`."""
    node = topo.current
    g = topo.graph
    region = g.nodes[node]["region"]
    min_cells = params.min_area_m2 / CELL_M ** 2
    if region is None or region.sum() < 2 * min_cells:
        return []
    # on the region's box and a ring wider than the reach (a big building's map is never copied whole)
    (r0, r1), (c0, c1) = box(region, FURNITURE_REACH + 2)
    win = (slice(r0, r1), slice(c0, c1))
    doors = np.zeros((r1 - r0, c1 - c0), bool)
    for d in topo.doors.values():
        draw_segment(doors, d.ends[0], d.ends[1], door_thickness, origin=(r0, c0))
    cand = open_[win] & ~doors
    for n, d in g.nodes(data=True):
        if n != node and d["status"] == "explored" and d["region"] is not None:
            cand &= ~d["region"][win]
    reg = region[win]
    comps, _ = ndimage.label(cand, structure=_EIGHT)
    touching = np.unique(comps[reg & (comps > 0)])
    room = np.isin(comps, touching[touching > 0]) & (ndimage.distance_transform_edt(~reg) <= FURNITURE_REACH)
    if room.sum() < 2 * min_cells:
        return []
    off = np.array([r0, c0], np.float64)
    robot = np.asarray(robot_rc, np.float64) - off
    wall_w, explored_w = wall[win], explored[win]
    on_tall = _tall_ends(None if tall is None else tall[win], params)

    def accept(pas: Passage) -> bool:
        if not (_observed_wall_end(pas.p, wall_w) and _observed_wall_end(pas.q, wall_w)):
            return False
        if on_tall is not None and not on_tall(pas):
            return False
        line = np.zeros(room.shape, bool)
        draw_segment(line, pas.p, pas.q, 1)
        if not explored_w[line & ~wall_w].all():
            return False
        if segment_distance(robot, pas.p, pas.q) < _ROBOT_CLEARANCE:
            return False
        mid = (pas.p + pas.q) / 2 + off
        return all(np.hypot(*(mid - np.asarray(m))) > pas.width_m / CELL_M for m in refused)

    parts, cuts = split_region(room, params, accept=accept, memo=memo)
    if parts.max() <= 1 or not cuts:
        return []
    full = np.zeros(open_.shape, np.int32)
    full[win] = parts
    keep = part_at(full, robot_rc, _ROBOT_CLEARANCE + _PART_RADIUS)
    if keep == 0:
        return []
    return divide_node(topo, node, full, [c.shifted(off) for c in cuts], free, keep, UNEXPLORED)

