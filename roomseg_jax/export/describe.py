"""Rooms and their boundaries from a label image (``record.Room``, ``record.Boundary``).

Rooms: area, centroid, a reachable centre, bounding box, outline (``cv2.findContours``, outer rings and
holes, simplified to within one cell) and neighbours. Boundaries, where no exploration found them
(an offline segmenter returns labels only): two rooms meet where cells within ``reach_m`` of both,
counted through free or labelled cells (a wall between two rooms is no boundary), form an 8-connected
patch; each patch at least ``MIN_OPENING_M`` wide (a robot's width) is one boundary. Its line is
the patch's cells where the rooms touch (or the free gap between them); its end points are that
line's extremes along its main axis, its width their distance, its waypoints the room cells nearest its middle. It is a ``door`` when the width
is that of a door opening (``DOOR_WIDTH_M``: the extrusion rule of ``sim.maps_io``, which puts a door
frame on a ground-truth cut of 0.5-1.3 m between walls), else a ``passage`` (an open-plan cut).
With an exploration's doors (``explore.types.Door``) the boundaries are those doors
(:func:`boundaries_from`), their rooms read under their waypoints as ``explore.run.outputs.rooms_json`` does.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from roomseg_jax.export.record import Boundary, Room

DOOR_WIDTH_M = (0.5, 1.3)   # sim.maps_io.DOOR_MIN_M / DOOR_MAX_M (tests/test_result_writer.py checks)
REACH_M = 0.15              # how far apart two rooms' cells may be and still meet (segmenters' 0-lines)
MIN_OPENING_M = 0.4         # narrower meetings (rooms touching at a corner) let no robot through: none
_EIGHT = np.ones((3, 3), bool)


def _window(box, pad: int, shape) -> tuple[slice, slice]:
    (r0, c0, r1, c1) = box
    return slice(max(r0 - pad, 0), min(r1 + pad, shape[0])), slice(max(c0 - pad, 0), min(c1 + pad, shape[1]))


def _outline(mask: np.ndarray, offset) -> tuple:
    """Polygons of ``mask`` bool[h, w]: each (outer ring, hole rings...) of float[N, 2] (row, col)."""
    contours, hierarchy = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return ()
    polys = {}
    for i, c in enumerate(contours):
        ring = cv2.approxPolyDP(c, 1.0, True)[:, 0, ::-1].astype(np.float64) + offset   # (x, y) -> (row, col)
        if len(ring) < 3:
            continue
        parent = int(hierarchy[0][i][3])
        if parent < 0:
            polys.setdefault(i, [None])[0] = ring
        else:
            polys.setdefault(parent, [None]).append(ring)
    return tuple(tuple(rings) for rings in polys.values() if rings[0] is not None)


def _centre(mask: np.ndarray, centroid_local: np.ndarray) -> np.ndarray:
    r, c = (int(v) for v in np.floor(centroid_local))
    if 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1] and mask[r, c]:
        return np.array([r + 0.5, c + 0.5])
    dist = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
    r, c = np.unravel_index(int(np.argmax(dist)), mask.shape)
    return np.array([r + 0.5, c + 0.5])


def rooms_of(labels: np.ndarray, resolution: float, neighbours: dict | None = None) -> list[Room]:
    """``Room`` per id of ``labels`` int[H, W] (0 = none); ``neighbours`` {id: set of ids}."""
    labels = np.asarray(labels)
    rooms = []
    for i, sl in enumerate(ndimage.find_objects(labels.astype(np.int64)), start=1):
        if sl is None:
            continue
        mask = labels[sl] == i
        offset = np.array([sl[0].start, sl[1].start], np.float64)
        rr, cc = np.nonzero(mask)
        local = np.array([rr.mean() + 0.5, cc.mean() + 0.5])
        rooms.append(Room(id=i, area_m2=round(float(mask.sum()) * resolution ** 2, 4), centroid=local + offset,
                          centre=_centre(mask, local) + offset,
                          bbox=(sl[0].start, sl[1].start, sl[0].stop, sl[1].stop),
                          outline=_outline(mask, offset), neighbours=tuple(sorted((neighbours or {}).get(i, ())))))
    return rooms


def _patch_boundary(patch: np.ndarray, a_mask: np.ndarray, b_mask: np.ndarray, offset, resolution) -> tuple:
    """(ends float[2, 2], waypoints float[2, 2], width_m) of one meeting patch (window coordinates)."""
    pts = np.argwhere(patch).astype(np.float64) + 0.5
    centred = pts - pts.mean(0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0] if len(pts) > 1 else np.array([1.0, 0.0])
    proj = centred @ axis
    ends = np.stack([pts[proj.argmin()], pts[proj.argmax()]])
    mid = pts.mean(0)
    waypoints = []
    for m in (a_mask, b_mask):
        cand = m & ~patch
        cells = np.argwhere(cand if cand.any() else m).astype(np.float64) + 0.5
        waypoints.append(cells[np.argmin(((cells - mid) ** 2).sum(1))])
    width_m = (float(proj.max() - proj.min()) + 1.0) * resolution
    return ends + offset, np.stack(waypoints) + offset, round(width_m, 3)


def derive_boundaries(labels: np.ndarray, free: np.ndarray, resolution: float,
                      reach_m: float = REACH_M) -> list[Boundary]:
    """The boundaries between the rooms of ``labels`` int[H, W] on map ``free`` bool[H, W] (module
    docstring); ids 1..N in the order of the room pairs."""
    labels = np.asarray(labels)
    reach = max(1, int(np.ceil(reach_m / resolution - 1e-9)))
    boxes = ndimage.find_objects(labels.astype(np.int64))
    traversable = np.asarray(free, bool) | (labels > 0)
    out = []
    for a, sl_a in enumerate(boxes, start=1):
        if sl_a is None:
            continue
        win = _window((sl_a[0].start, sl_a[1].start, sl_a[0].stop, sl_a[1].stop), reach + 1, labels.shape)
        lab, trav = labels[win], traversable[win]
        grown_a = ndimage.binary_dilation(lab == a, _EIGHT, iterations=reach, mask=trav)
        for b in np.unique(lab[ndimage.binary_dilation(grown_a, _EIGHT, iterations=reach, mask=trav)]):
            if b <= a:
                continue
            sl_b = boxes[b - 1]
            box = (min(sl_a[0].start, sl_b[0].start), min(sl_a[1].start, sl_b[1].start),
                   max(sl_a[0].stop, sl_b[0].stop), max(sl_a[1].stop, sl_b[1].stop))
            w = _window(box, reach + 1, labels.shape)
            lab_w, trav_w = labels[w], traversable[w]
            a_m, b_m = lab_w == a, lab_w == b
            zone = (ndimage.binary_dilation(a_m, _EIGHT, iterations=reach, mask=trav_w)
                    & ndimage.binary_dilation(b_m, _EIGHT, iterations=reach, mask=trav_w))
            zone &= a_m | b_m | (lab_w == 0)
            parts, n = ndimage.label(zone, _EIGHT)
            offset = np.array([w[0].start, w[1].start], np.float64)
            a1 = ndimage.binary_dilation(a_m, _EIGHT)
            b1 = ndimage.binary_dilation(b_m, _EIGHT)
            contact = (a1 & b1) | ((lab_w == 0) & trav_w)   # where they touch, or the free gap between
            for p in range(1, n + 1):
                patch = parts == p
                line = patch & contact
                patch = line if line.any() else patch
                ends, waypoints, width = _patch_boundary(patch, a_m, b_m, offset, resolution)
                if width < MIN_OPENING_M:
                    continue
                kind = "door" if DOOR_WIDTH_M[0] <= width <= DOOR_WIDTH_M[1] else "passage"
                out.append(Boundary(id=len(out) + 1, kind=kind, ends=ends, waypoints=waypoints, width_m=width,
                                    rooms=(int(a), int(b))))
    return out


def boundaries_from(doors, labels: np.ndarray, resolution: float) -> list[Boundary]:
    """``Boundary`` per door of an exploration: ``doors`` {id: door} or a sequence of objects with
    ``ends``, ``waypoints`` (cells) and ``kind``; their rooms are the labels under the waypoints."""
    items = doors.items() if isinstance(doors, dict) else enumerate(doors, start=1)
    out = []
    for k, d in sorted(items, key=lambda kv: kv[0]):
        ends, wps = np.asarray(d.ends, np.float64), np.asarray(d.waypoints, np.float64)
        ids = []
        for r, c in wps.astype(np.int64):
            ok = 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1]
            ids.append(int(labels[r, c]) if ok else 0)
        width = round(float(np.linalg.norm(ends[0] - ends[1])) * resolution, 3)
        out.append(Boundary(id=int(k), kind=str(getattr(d, "kind", "door")), ends=ends, waypoints=wps,
                            width_m=width, rooms=(ids[0], ids[1])))
    return out


def neighbours_of(boundaries) -> dict[int, set]:
    """{room id: ids of the rooms across its boundaries}."""
    out: dict[int, set] = {}
    for b in boundaries:
        a, c = b.rooms
        if a and c and a != c:
            out.setdefault(a, set()).add(c)
            out.setdefault(c, set()).add(a)
    return out


def describe(labels: np.ndarray, free: np.ndarray, resolution: float, doors=None) -> tuple[list, list]:
    """(rooms, boundaries) of ``labels`` int[H, W] on ``free`` bool[H, W]: the boundaries derived from
    the labels, or those of ``doors`` (an exploration's, :func:`boundaries_from`)."""
    bounds = (derive_boundaries(labels, free, resolution) if doors is None
              else boundaries_from(doors, labels, resolution))
    return rooms_of(labels, resolution, neighbours_of(bounds)), bounds


__all__ = ["DOOR_WIDTH_M", "describe", "rooms_of", "derive_boundaries", "boundaries_from", "neighbours_of"]
