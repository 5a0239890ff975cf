"""An episode's final rooms (paper Sec. III-B: a room's segment is its MCL), computed once, by
``episode.finish``, from the final map.

Final labels: on the episode's final map the free cells are split by every door of the topology
map drawn as a virtual wall; each 8-connected part goes to the topology node whose seed or entry
waypoint lies in it (parts no node claims get 0); door-wall cells, and with ``fill="rooms"`` the
non-wall obstacles and small holes inside a room (furniture: ground truths drawn on the unfurnished
plan count them as room), take the label of the nearest room cell within ``fill_radius`` cells, and
so do obstacle cells within ``grow_cells`` of a room (wall points spill about a cell into the
room). Ids are 1..N in node order, 0 = no room.

:func:`final_rooms` is the whole step: the online passages merged back (the final map decides,
``split.merge_online``), each door-bounded room cut at its passages on the final wall-only map
(``split.split_rooms``), the labels, and regions under ``runner.min_room_m2`` merged into a
neighbour (``small_rooms.merge_small_rooms``: their ids no longer occur).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import ndimage

from roomseg_jax.explore.rooms import small_rooms
from roomseg_jax.explore.rooms import split as room_split
from roomseg_jax.explore.rooms.topology import TopologyMap
from roomseg_jax.morphology import box

_EIGHT = np.ones((3, 3), bool)


def final_rooms(topo: TopologyMap, maps: dict, crop: tuple[int, int], fill: str, resolution: float, config,
                door_only: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """(labels int32[rows, cols], door-only labels or None) of an episode's final ``maps`` (free /
    wall / explored bool[H, W], optional tall) cropped to ``crop`` (rows, cols), ``resolution`` m per
    cell, ``config`` the run's ``roomseg_jax.config.Config``. The door-only labels (the paper's rooms:
    passages left out) only with ``door_only`` and where passages cut the rooms; else None (they are
    the labels). Mutates ``topo``: online passages merged back, the final passages added, each
    node's ``label``, the small rooms' ``merged_into``."""
    rows, cols = crop
    args = (topo, maps["free"], maps["wall"], maps["explored"], config.frontier.door_thickness, fill)
    grow = config.runner.label_grow_cells
    if config.passages.enabled:
        # the online cuts served the exploration's order; the output's are the final map's, each
        # door-bounded room cut with the whole of it in view (the cut needs the rooms' labels)
        room_split.merge_online(topo)
        labels = final_labels(*args, grow_cells=grow)
        room_split.split_rooms(topo, labels, maps["explored"] & ~maps["wall"], maps["free"], config.passages,
                               tall=maps.get("tall"))
    cut = any(d.kind == "passage" for d in topo.doors.values())
    door_rooms = final_labels(*args, grow_cells=grow, kinds=("door",)) if cut and door_only else None
    if cut or not config.passages.enabled:   # last: each node's ``label`` is the final rooms' id
        labels = final_labels(*args, grow_cells=grow)
    labels = small_rooms.merge_small_rooms(labels[:rows, :cols], config.runner.min_room_m2, resolution, topo=topo)
    if door_rooms is not None:
        door_rooms = small_rooms.merge_small_rooms(door_rooms[:rows, :cols], config.runner.min_room_m2, resolution)
    return labels, door_rooms


def final_labels(topo: TopologyMap, free: np.ndarray, wall: np.ndarray, explored: np.ndarray,
                 thickness: int, fill: str = "free", fill_radius: int = 20, grow_cells: int = 1,
                 kinds: Sequence[str] = ("door", "passage")) -> np.ndarray:
    """int32[H, W] room ids 1..N (node order), 0 = no room. ``free``/``wall``/``explored`` bool[H, W].
    ``kinds``: the boundaries that divide rooms (``("door",)``: the paper's rooms; the nodes a
    passage split then share one room, the first node's)."""
    if fill not in ("free", "rooms"):
        raise ValueError(f"fill must be 'free' or 'rooms', got {fill!r}")
    walls = topo.door_walls(free.shape, thickness, kinds)
    parts, _ = ndimage.label(free & ~walls, structure=np.ones((3, 3), bool))
    labels = np.zeros(free.shape, np.int32)
    next_id = 1
    for node in topo.graph.nodes:   # each node's ``label``: this call's room id, none where it claims nothing
        topo.graph.nodes[node].pop("label", None)
    for node in sorted(topo.graph.nodes):
        ids = {int(parts[int(a[0]), int(a[1])]) for a in topo.anchors(node)
               if 0 <= int(a[0]) < free.shape[0] and 0 <= int(a[1]) < free.shape[1]}
        ids.discard(0)
        ids = [i for i in ids if not (labels[parts == i] > 0).any()]  # a part goes to the first claimant
        if not ids:
            continue
        labels[np.isin(parts, ids)] = next_id
        topo.graph.nodes[node]["label"] = next_id
        next_id += 1
    if not labels.any():
        return labels
    # the rest on the rooms' bounding box and a ring wider than any reach below: the same answer as
    # on the whole map (every room cell lies inside, and the ring joins the outside as the map's
    # border would), at a fraction of a big building's cost
    (r0, r1), (c0, c1) = box(labels > 0, max(fill_radius, grow_cells) + 2)
    win = (slice(r0, r1), slice(c0, c1))
    sub, free_b, wall_b, explored_b = labels[win], free[win], wall[win], explored[win]
    target = walls[win] & free_b
    if fill == "rooms":
        target = target | (explored_b & ~wall_b & ~free_b) | _furniture_holes(sub, wall_b)
    dist, (ri, ci) = ndimage.distance_transform_edt(sub == 0, return_indices=True)
    # depth points of a wall face spill into the free cell before it: the obstacle map is about a
    # cell fatter than the wall, so the ring of ``grow_cells`` cells around a room is its own
    take = (target & (dist <= fill_radius)) | (explored_b & ~free_b & (dist <= grow_cells))
    take &= sub == 0
    sub[take] = sub[ri[take], ci[take]]   # a view: writes into labels
    return labels


def _furniture_holes(labels: np.ndarray, wall: np.ndarray) -> np.ndarray:
    """bool[H, W]: the unlabelled cells enclosed by rooms whose 8-connected hole touches no wall cell.

    A hole bounded by furniture alone is a footprint the views never reached (room, in a ground
    truth drawn on the unfurnished plan); one that meets the wall band is a wall block or pillar
    standing free in the rooms (a building's inner ring of walls), which is no room's."""
    holes = ndimage.binary_fill_holes(labels > 0) & (labels == 0)
    parts, n = ndimage.label(holes, structure=_EIGHT)
    if n == 0:
        return holes
    walled = np.zeros(n + 1, bool)
    walled[parts[ndimage.binary_dilation(wall, structure=_EIGHT) & holes]] = True
    return holes & ~walled[parts]
