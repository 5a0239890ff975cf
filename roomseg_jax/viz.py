"""Pictures of an episode: rooms, doors, waypoints, the topology graph and the robot's path.

:func:`overlay` returns a BGR uint8 image (OpenCV order, ready for ``cv2.imwrite``) in the label
grid's pixel frame, scaled up by ``scale`` for small maps; :func:`map_frame` draws one frame of a
replay (the agent's map, pose, doors and rooms so far) at a fixed size.

Room colours come from a colouring of the room adjacency graph (:func:`room_colouring`): two rooms are
adjacent when their label regions come within ``2 * reach`` cells of each other (each room is grown
``reach`` cells into the unlabelled cells around it, nearest room first, and rooms that then touch are
neighbours), or when a door or passage joins them. A greedy DSATUR colouring over :data:`PALETTE` (12
colours at least 32 CIELAB units apart, the first five at least 50) gives neighbours different
colours; it depends only on the labels (and the extra edges), so the same labels always give the
same picture. Every room picture of the project takes its colours here (:func:`colour_labels`).
"""

from __future__ import annotations

import cv2
import networkx as nx
import numpy as np
from scipy import ndimage

# RGB, farthest-point picked in CIELAB from lightness 60-85 / chroma 25-60 colours, away from the
# greys (free, walls), black (no room), white (unknown) and the red / blue / green / yellow drawings
_PALETTE_RGB = ((228, 100, 172), (28, 148, 244), (20, 236, 196), (228, 140, 92), (196, 220, 124),
                (20, 212, 252), (220, 180, 252), (100, 156, 124), (196, 132, 148), (244, 100, 116),
                (180, 148, 36), (108, 148, 188))
PALETTE = np.array([c[::-1] for c in _PALETTE_RGB], np.uint8)   # uint8[12, 3] BGR
REACH_CELLS = 5          # rooms within 2 x this many cells (0.5 m at 5 cm) of each other are neighbours:
                         # across a wall (gaps between recorded episodes' rooms: 0-3 and 5-8 cells)

UNKNOWN_BGR = (255, 255, 255)
FREE_BGR = (215, 215, 215)
SEEN_BGR = (238, 238, 238)   # observed, neither free nor obstacle (floor under furniture)
OBSTACLE_BGR = (70, 70, 70)
DOOR_BGR = (0, 0, 230)
PASSAGE_BGR = (200, 0, 200)   # a passage (no door frame, ``explore.rooms.passages``): magenta, not a door's red
WAYPOINT_BGR = (230, 60, 0)
EDGE_BGR = (0, 160, 0)
NODE_BGR = (0, 120, 0)
PATH_BGR = (0, 200, 255)
ROBOT_BGR = (20, 20, 200)


def colour(index: int) -> np.ndarray:
    """uint8[3] BGR of colour ``index`` >= 0: :data:`PALETTE`, then (beyond 12, a graph this dense is
    rare) golden-angle hues, distinct from each other and from the palette's indices."""
    if index < len(PALETTE):
        return PALETTE[index]
    hue = ((index - len(PALETTE)) * 137.508 + 11.0) % 180
    hsv = np.array([[[hue, 170, 215]]], np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0]


def room_adjacency(labels: np.ndarray, reach: int = REACH_CELLS) -> list[tuple[int, int]]:
    """Sorted (i, j), i < j, of the rooms of ``labels`` int[H, W] (0 = none) that are neighbours: each
    room grown ``reach`` cells into the unlabelled cells (nearest room), then 8-adjacent."""
    lab = np.asarray(labels)
    if not (lab > 0).any():
        return []
    if reach > 0 and (lab == 0).any():   # on the rooms' bounding box and a margin only
        rows, cols = np.nonzero(lab.any(1))[0], np.nonzero(lab.any(0))[0]
        r0, r1 = max(rows[0] - reach, 0), rows[-1] + reach + 1
        c0, c1 = max(cols[0] - reach, 0), cols[-1] + reach + 1
        lab = lab[r0:r1, c0:c1]
        dist, (ri, ci) = ndimage.distance_transform_edt(lab == 0, return_indices=True)
        lab = np.where((lab == 0) & (dist <= reach), lab[ri, ci], lab)
    big = int(lab.max()) + 1
    codes = []
    for a, b in ((lab[1:], lab[:-1]), (lab[:, 1:], lab[:, :-1]), (lab[1:, 1:], lab[:-1, :-1]),
                 (lab[1:, :-1], lab[:-1, 1:])):
        m = (a > 0) & (b > 0) & (a != b)
        a, b = a[m].astype(np.int64), b[m].astype(np.int64)
        codes.append(np.minimum(a, b) * big + np.maximum(a, b))
    codes = np.unique(np.concatenate(codes))
    return [(int(c // big), int(c % big)) for c in codes]


def room_colouring(labels: np.ndarray, reach: int = REACH_CELLS, extra_edges=(),
                   keep: dict | None = None) -> dict[int, int]:
    """{room id: colour index} with different indices for neighbouring rooms (:func:`room_adjacency`
    plus ``extra_edges`` (i, j), e.g. the rooms a door joins). Without ``keep``: networkx's greedy DSATUR
    on the graph built in id order (deterministic). ``keep`` {id: index} (a replay's previous frame):
    those rooms keep their index where no neighbour kept it first (in id order), the others take the
    smallest index their neighbours leave free, most-constrained first."""
    ids = sorted(int(i) for i in np.unique(labels) if i > 0)
    g = nx.Graph()
    g.add_nodes_from(ids)
    present = set(ids)
    edges = set(room_adjacency(labels, reach))
    edges |= {(min(int(a), int(b)), max(int(a), int(b))) for a, b in extra_edges
              if int(a) != int(b) and int(a) in present and int(b) in present}
    g.add_edges_from(sorted(edges))
    if keep is None:
        return {int(n): int(c) for n, c in nx.greedy_color(g, strategy="saturation_largest_first").items()}
    out: dict[int, int] = {}
    for n in ids:
        c = keep.get(n)
        if c is not None and all(out.get(m) != c for m in g[n]):
            out[n] = int(c)
    while len(out) < len(ids):
        left = [n for n in ids if n not in out]
        n = max(left, key=lambda k: (len({out[m] for m in g[k] if m in out}), g.degree(k), -k))
        used = {out[m] for m in g[n] if m in out}
        out[n] = next(c for c in range(len(ids) + 1) if c not in used)
    return out


def colour_table(labels: np.ndarray, colouring: dict | None = None, **kwargs) -> np.ndarray:
    """uint8[max id + 1, 3] BGR lookup (``table[labels]`` colours a label image), row 0 black;
    ``colouring`` {id: index} (default :func:`room_colouring` of ``labels`` with ``kwargs``)."""
    colouring = room_colouring(labels, **kwargs) if colouring is None else colouring
    table = np.zeros((int(np.max(labels, initial=0)) + 1, 3), np.uint8)
    for i, c in colouring.items():
        if 0 < i < len(table):
            table[i] = colour(c)
    return table


def colour_labels(labels: np.ndarray, **kwargs) -> np.ndarray:
    """uint8[H, W, 3] BGR picture of ``labels`` int[H, W]: neighbours in different colours, black = 0."""
    labels = np.asarray(labels)
    return colour_table(labels, **kwargs)[np.where(labels > 0, labels, 0)]


def _pt(rc, scale: float) -> tuple[int, int]:
    return int(round(float(rc[1]) * scale)), int(round(float(rc[0]) * scale))


def _door_edges(labels: np.ndarray, doors) -> list[tuple[int, int]]:
    """(i, j) of the rooms under each door's two waypoints (doors: ``types.Door``-like)."""
    h, w = labels.shape
    out = []
    for d in doors:
        ids = []
        for wp in getattr(d, "waypoints", ()):
            r, c = int(wp[0]), int(wp[1])
            ids.append(int(labels[r, c]) if 0 <= r < h and 0 <= c < w else 0)
        if len(ids) == 2 and ids[0] and ids[1] and ids[0] != ids[1]:
            out.append((ids[0], ids[1]))
    return out


def overlay(labels: np.ndarray, free: np.ndarray, obstacle: np.ndarray, topo=None,
            path: np.ndarray | None = None, scale: int | None = None) -> np.ndarray:
    """BGR uint8[H*s, W*s, 3]: labels int[H, W] coloured (neighbours differ), free (unlabelled) light
    grey, obstacles dark grey; doors (red), passages (magenta), their waypoints (blue), graph edges
    between room centres (green), path (yellow)."""
    h, w = labels.shape
    scale = scale or max(1, int(np.ceil(600 / max(h, w))))
    doors = list(topo.doors.values()) if topo is not None else []
    table = colour_table(labels, extra_edges=_door_edges(labels, doors))
    img = np.full((h, w, 3), 255, np.uint8)
    img[free] = FREE_BGR
    img[labels > 0] = table[labels[labels > 0]]
    img[obstacle & (labels == 0)] = OBSTACLE_BGR
    img = cv2.resize(img, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    if path is not None and len(path) > 1:
        pts = np.array([_pt(p, scale) for p in path], np.int32)
        cv2.polylines(img, [pts], False, PATH_BGR, max(1, scale // 2))
    if topo is not None:
        centres = {}
        for n, d in topo.graph.nodes(data=True):
            lab = d.get("label")
            if lab:
                rr, cc = np.nonzero(labels == lab)
                if len(rr):
                    centres[n] = (rr.mean(), cc.mean())
        for u, v in {(min(a, b), max(a, b)) for a, b in topo.graph.edges()}:
            if u in centres and v in centres:
                cv2.line(img, _pt(centres[u], scale), _pt(centres[v], scale), EDGE_BGR, max(1, scale // 2))
        for d in doors:
            colour = PASSAGE_BGR if getattr(d, "kind", "door") == "passage" else DOOR_BGR
            cv2.line(img, _pt(d.ends[0], scale), _pt(d.ends[1], scale), colour, max(2, scale))
            for wp in d.waypoints:
                cv2.circle(img, _pt(wp, scale), max(2, scale), WAYPOINT_BGR, -1)
        for n, c in centres.items():
            cv2.circle(img, _pt(c, scale), max(3, 2 * scale), NODE_BGR, -1)
    return img


def frame_size(shape: tuple[int, int], max_side: int = 320) -> tuple[int, int, float]:
    """(height px, width px, pixels per cell) of a :func:`map_frame` of a ``shape`` (rows, cols) map:
    the longer side ``max_side`` pixels, both sides even (video codecs want them even)."""
    h, w = int(shape[0]), int(shape[1])
    s = max_side / max(h, w, 1)
    fh, fw = max(2, 2 * int(round(h * s / 2))), max(2, 2 * int(round(w * s / 2)))
    return fh, fw, s


def map_frame(explored: np.ndarray, free: np.ndarray, obstacle: np.ndarray, pose=None, doors=(),
              labels: np.ndarray | None = None, path=None, max_side: int = 320,
              colouring: dict | None = None) -> np.ndarray:
    """BGR uint8[fh, fw, 3] (:func:`frame_size`): one replay frame of an agent's map (bool[H, W]:
    ``explored``, ``free``, ``obstacle``; unknown white, free light grey, obstacles dark grey), its rooms
    so far (``labels`` int[H, W] on free cells, colours from ``colouring`` {id: index} or
    :func:`room_colouring`), doors (red; ``doors``: (row, col) end pairs float[2, 2]), the path (yellow;
    (row, col) points) and the robot (``pose`` (row, col, heading rad): a disc with a heading tick)."""
    h, w = free.shape
    fh, fw, _ = frame_size((h, w), max_side)
    img = np.full((h, w, 3), UNKNOWN_BGR, np.uint8)
    img[explored] = SEEN_BGR
    img[free] = FREE_BGR
    if labels is not None and (labels > 0).any():
        table = colour_table(labels, colouring)
        room = (labels > 0) & ~obstacle
        img[room] = table[labels[room]]
    img[obstacle] = OBSTACLE_BGR
    interp = cv2.INTER_NEAREST if fh >= h else cv2.INTER_AREA
    img = cv2.resize(img, (fw, fh), interpolation=interp)
    sy, sx = fh / h, fw / w

    def pt(rc):
        return int(round(float(rc[1]) * sx)), int(round(float(rc[0]) * sy))

    thick = max(1, int(round(min(sx, sy))))
    if path is not None and len(path) > 1:
        cv2.polylines(img, [np.array([pt(p) for p in path], np.int32)], False, PATH_BGR, thick)
    for ends in doors:
        cv2.line(img, pt(ends[0]), pt(ends[1]), DOOR_BGR, max(2, thick + 1))
    if pose is not None:
        r = max(3, int(round(4 * min(sx, sy))))
        c = pt(pose)
        tip = pt((pose[0] + 2.5 * r / sy * np.sin(pose[2]), pose[1] + 2.5 * r / sx * np.cos(pose[2])))
        cv2.circle(img, c, r, ROBOT_BGR, -1)
        cv2.line(img, c, tip, ROBOT_BGR, max(1, r // 2))
    return img
