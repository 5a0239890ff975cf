"""The typed records of a segmentation result: ``Room``, ``Boundary`` (a door or passage between two
rooms) and ``Segmentation`` (labels, rooms, boundaries, graph, metrics), on the input map's grid.

Geometry is kept in cells, ``(row, col)`` continuous (cell (r, c) spans [r, r+1) x [c, c+1)); the map
frame's metres come from ``Segmentation.map`` (``maps.GridMap.to_xy``) when the result is written.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class Room:
    """One room: ``id`` (its value in the labels), ``area_m2``, ``centroid`` float[2] (row, col) mean of
    its cells' centres, ``centre`` float[2] a reachable centre (a cell centre inside the room: the
    centroid's cell when the room holds it, else the cell farthest from the room's border, as
    ipa_room_segmentation's MapSegmentation returns a room centre the robot can drive to), ``bbox``
    (row0, col0, row1, col1) cell bounds (exclusive ends), ``outline`` list of rings (the first the
    outer one, then holes), each float[N, 2] (row, col) cell corners, and ``neighbours`` (room ids)."""

    id: int
    area_m2: float
    centroid: np.ndarray
    centre: np.ndarray
    bbox: tuple[int, int, int, int]
    outline: tuple
    neighbours: tuple[int, ...] = ()


@dataclasses.dataclass(frozen=True)
class Boundary:
    """A door or passage between two rooms: ``id``, ``kind`` ("door" | "passage"), ``ends`` float[2, 2]
    its two end points and ``waypoints`` float[2, 2] one point inside each room ((row, col) cells),
    ``width_m`` and ``rooms`` (the room ids on the two sides, 0 where none). Same fields as
    ``explore.types.Door`` (``ends``, ``waypoints``, ``kind``), so the pictures draw either."""

    id: int
    kind: str
    ends: np.ndarray
    waypoints: np.ndarray
    width_m: float
    rooms: tuple[int, int]


@dataclasses.dataclass(frozen=True, eq=False)
class Segmentation:
    """A segmentation result on the input map's grid: ``labels`` int32[H, W] (0 = no room), ``map``
    (the ``maps.GridMap`` it segments), ``rooms`` and ``boundaries`` (``describe.describe``),
    ``method``, ``metrics`` (scores against the map's ground truth when it has one, else counts) and,
    for an exploration episode, ``topology`` (its ``topology.json``) and ``extra`` (the episode's other
    records: trajectory, coverage). ``graph``: rooms as nodes, boundaries as edges (networkx)."""

    labels: np.ndarray
    map: Any
    rooms: tuple
    boundaries: tuple
    method: str = ""
    metrics: dict = dataclasses.field(default_factory=dict)
    topology: dict | None = None
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def graph(self):
        """networkx.MultiGraph: a node per room (``area_m2``, ``centre``), an edge per boundary between
        two rooms (key = boundary id; ``kind``, ``width_m``)."""
        import networkx as nx
        g = nx.MultiGraph()
        for r in self.rooms:
            g.add_node(r.id, area_m2=r.area_m2, centre=tuple(r.centre))
        for b in self.boundaries:
            if b.rooms[0] and b.rooms[1]:
                g.add_edge(b.rooms[0], b.rooms[1], key=b.id, kind=b.kind, width_m=b.width_m)
        return g

    def room(self, room_id: int) -> Room:
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(f"no room {room_id}; rooms are {', '.join(str(r.id) for r in self.rooms) or 'none'}")

    def write(self, out, overlay: bool = True):
        """Writes the result's files into folder ``out`` (``writer.write_result``); returns the paths."""
        from roomseg_jax.export.writer import write_result
        return write_result(self, out, overlay=overlay)


__all__ = ["Room", "Boundary", "Segmentation"]
