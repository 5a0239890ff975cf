"""The one writer of a segmentation result (``record.Segmentation``), offline or explored.

Files, all in the input map's grid and frame (its resolution and map_server origin):
* ``labels.npy`` (int32, 0 = no room), ``labels.png`` (16-bit room ids) and ``labels.yaml`` beside it
  (map_server, ``mode: raw``): ``explore.run.outputs.write_label_files``, the files a run's episode has;
* ``rooms.json``: ``resolution``, ``origin``; per room ``id``, ``area_m2``, ``centroid``, ``centre`` (a
  reachable centre), ``bbox`` [x0, y0, x1, y1], ``polygon`` (outer ring of its largest piece),
  ``outline`` (every piece: rings, the outer first), ``neighbours``; per door / passage (``doors``)
  ``id``, ``kind``, ``ends``, ``waypoints``, ``width_m``, ``rooms``. Every coordinate in map-frame
  metres, and again in cells under the same name + ``_cells`` ((row, col); bbox_cells [row0, col0,
  row1, col1), exclusive ends). The metre keys are those of a run's ``rooms.json``
  (``explore.run.outputs.rooms_json``);
* ``topology.json``: an exploration's own (``explore.run.outputs.topology_json``), else the room graph as
  node-link JSON (nodes: rooms with ``centre``, ``area_m2``; links: ``door`` id, ``kind``, ``width_m``,
  ``door_ends``), the key names of a run's;
* ``rooms.geojson`` (``export.geojson``), ``metrics.json``, ``map_free.npy`` (the map's free cells,
  bool) and ``overlay.png`` (``viz.overlay``: rooms, doors red, passages magenta, waypoints, graph);
* an exploration's other records (``Segmentation.extra``, e.g. ``trajectory.json``, ``coverage.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from roomseg_jax.export.geojson import feature_collection

# the files every result writes (a run's episode adds trajectory.json, coverage.json, replay.mp4)
RESULT_FILES = ("labels.npy", "labels.png", "labels.yaml", "map_free.npy", "metrics.json", "rooms.json",
                "topology.json", "rooms.geojson", "overlay.png")


def _xy(grid, rc) -> list:
    return np.round(grid.to_xy(np.asarray(rc, np.float64)), 4).tolist()


def _cells(rc) -> list:
    return np.round(np.asarray(rc, np.float64), 3).tolist()


def rooms_record(seg) -> dict:
    """``rooms.json`` of a result (module docstring)."""
    g = seg.map
    rooms = []
    for r in seg.rooms:
        r0, c0, r1, c1 = r.bbox
        lo, hi = _xy(g, (r1, c0)), _xy(g, (r0, c1))
        biggest = max(r.outline, key=lambda rings: len(rings[0]), default=None)
        rooms.append(dict(
            id=r.id, area_m2=r.area_m2, centroid=_xy(g, r.centroid), centroid_cells=_cells(r.centroid),
            centre=_xy(g, r.centre), centre_cells=_cells(r.centre),
            bbox=[lo[0], lo[1], hi[0], hi[1]], bbox_cells=[int(r0), int(c0), int(r1), int(c1)],
            polygon=_xy(g, biggest[0]) if biggest is not None else [],
            polygon_cells=_cells(biggest[0]) if biggest is not None else [],
            outline=[[_xy(g, ring) for ring in rings] for rings in r.outline],
            outline_cells=[[_cells(ring) for ring in rings] for rings in r.outline],
            neighbours=list(r.neighbours)))
    doors = [dict(id=b.id, kind=b.kind, ends=_xy(g, b.ends), ends_cells=_cells(b.ends),
                  waypoints=_xy(g, b.waypoints), waypoints_cells=_cells(b.waypoints), width_m=b.width_m,
                  rooms=list(b.rooms)) for b in seg.boundaries]
    return dict(frame="map", resolution=g.resolution, origin=list(g.origin_xy), shape=list(g.shape),
                rooms=rooms, doors=doors)


def topology_record(seg) -> dict:
    """``topology.json``: the exploration's own, else the room graph (module docstring)."""
    if seg.topology is not None:
        return seg.topology
    g = seg.map
    nodes = [dict(id=r.id, centre=_xy(g, r.centre), area_m2=r.area_m2) for r in seg.rooms]
    links = [dict(source=b.rooms[0], target=b.rooms[1], key=b.id, door=b.id, kind=b.kind, width_m=b.width_m,
                  door_ends=_xy(g, b.ends)) for b in seg.boundaries if b.rooms[0] and b.rooms[1]]
    return dict(directed=False, multigraph=True, graph={}, nodes=nodes, links=links)


class _Drawn:
    """What ``viz.overlay`` draws of a result: ``doors`` and a ``graph`` whose nodes carry ``label``."""

    def __init__(self, seg):
        import networkx as nx
        self.doors = {b.id: b for b in seg.boundaries}
        self.graph = nx.MultiGraph()
        for r in seg.rooms:
            self.graph.add_node(r.id, label=r.id)
        for b in seg.boundaries:
            if b.rooms[0] and b.rooms[1]:
                self.graph.add_edge(*b.rooms)


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=1, default=_plain))


def write_result(seg, out, overlay: bool = True) -> dict[str, Path]:
    """Writes ``seg``'s files (module docstring) into folder ``out`` (created); {name: path}.
    ``overlay=False`` skips the picture."""
    from roomseg_jax.explore.run.outputs import write_label_files   # the run's label files, same bytes
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = np.asarray(seg.labels, np.int32)
    if labels.shape != seg.map.shape:
        raise ValueError(f"labels are {labels.shape} but the map {seg.map.source} is {seg.map.shape}")
    write_label_files(out, labels, seg.map)
    np.save(out / "map_free.npy", np.asarray(seg.map.free, bool))
    _json(out / "metrics.json", dict(seg.metrics))
    _json(out / "rooms.json", rooms_record(seg))
    _json(out / "topology.json", topology_record(seg))
    _json(out / "rooms.geojson", feature_collection(seg))
    for name, obj in seg.extra.items():
        _json(out / name, obj)
    if overlay:
        import cv2

        from roomseg_jax import viz
        from roomseg_jax.maps.grid import WORKING_CELL_M
        path = seg.extra.get("trajectory.json", {}).get("rc")   # working-grid cells (the run's)
        if path is not None and len(path):
            path = np.asarray(path, np.float64).reshape(-1, 2) * (WORKING_CELL_M / seg.map.resolution)
        img = viz.overlay(labels, seg.map.free, seg.map.obstacle, _Drawn(seg), path)
        cv2.imwrite(str(out / "overlay.png"), img)
    return {p.name: p for p in sorted(out.iterdir()) if p.is_file()}


__all__ = ["RESULT_FILES", "rooms_record", "topology_record", "write_result"]
