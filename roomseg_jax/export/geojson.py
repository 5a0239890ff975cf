"""``rooms.geojson``: a result's rooms and boundaries as GeoJSON (RFC 7946) in map-frame metres.

One Feature per room (``Polygon``, or ``MultiPolygon`` for a room in several pieces; outer rings
counter-clockwise, holes clockwise, every ring closed; properties ``kind: "room"``, ``room`` id,
``area_m2``, ``centre`` [x, y], ``neighbours``) and one per door or passage (``LineString`` between its
end points; ``kind: "door" | "passage"``, ``boundary`` id, ``width_m``, ``rooms``). Coordinates are
x, y metres of the map frame (map_server origin), not longitude / latitude: the collection says so in
its foreign member ``map_frame`` (frame name, resolution, origin), which RFC 7946 allows.
"""

from __future__ import annotations

import numpy as np


def _ring(rc: np.ndarray, to_xy, ccw: bool) -> list:
    xy = np.round(to_xy(rc), 4)
    x, y = xy[:, 0], xy[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))   # > 0: counter-clockwise
    if (area2 > 0) != ccw:
        xy = xy[::-1]
    pts = xy.tolist()
    return pts + [pts[0]]


def room_geometry(room, to_xy) -> dict | None:
    """GeoJSON geometry of a ``record.Room`` (None when it has no outline)."""
    polys = [[_ring(rings[0], to_xy, True)] + [_ring(h, to_xy, False) for h in rings[1:]] for rings in room.outline]
    if not polys:
        return None
    if len(polys) == 1:
        return {"type": "Polygon", "coordinates": polys[0]}
    return {"type": "MultiPolygon", "coordinates": polys}


def feature_collection(seg) -> dict:
    """The GeoJSON FeatureCollection of a ``record.Segmentation``."""
    grid = seg.map
    features = []
    for r in seg.rooms:
        geom = room_geometry(r, grid.to_xy)
        if geom is None:
            continue
        features.append({"type": "Feature", "id": f"room-{r.id}", "geometry": geom,
                         "properties": {"kind": "room", "room": r.id, "area_m2": r.area_m2,
                                        "centre": np.round(grid.to_xy(r.centre), 4).tolist(),
                                        "neighbours": list(r.neighbours)}})
    for b in seg.boundaries:
        features.append({"type": "Feature", "id": f"{b.kind}-{b.id}",
                         "geometry": {"type": "LineString", "coordinates": np.round(grid.to_xy(b.ends), 4).tolist()},
                         "properties": {"kind": b.kind, "boundary": b.id, "width_m": b.width_m,
                                        "rooms": list(b.rooms)}})
    return {"type": "FeatureCollection", "features": features,
            "map_frame": {"frame": "map", "units": "m", "resolution": grid.resolution,
                          "origin": list(grid.origin_xy)}}


__all__ = ["feature_collection", "room_geometry"]
