"""Minimum room area: label regions too small to be rooms are merged into a neighbour, not reported.

An episode's final labels can hold specks: a sliver of floor claimed by a node whose door was found at
the edge of what was seen, a corner glimpsed through a doorway, a few cells between two door walls. A
region (all cells of one label id) smaller than ``min_room_m2`` square metres is merged into the room
it shares the longest border with, or set to 0 (no room) when it touches none.

Units: areas in square metres, from the cell count x ``cell_m`` ** 2 (``cell_m`` metres per cell,
``sim.scene.CELL_M`` = 0.05 m, so 1 m2 = 400 cells); distances in cells.

Border: the number of 4-adjacent cell pairs (one cell in the region, one in the neighbour), the
regions' shared edge in cells. A region that touches no room directly (a thin wall or an unlabelled
gap between them) takes the room with the most cells within ``reach_cells`` (Chebyshev) of it; none
within reach: dropped to 0. Ties go to the smaller id. Regions are taken smallest first (ties: smaller
id) and areas are updated after each merge, so a speck beside a speck ends in the room they both touch.

Pure NumPy / SciPy; labels stay int32 and no id is created (merged ids simply no longer occur).
The default threshold, ``runner.min_room_m2`` = 1.0 m2, lies below the smallest ground-truth room of
the maps it was checked on (docs/DECISIONS.md 9.3).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from roomseg_jax.sim.scene import CELL_M

__all__ = ["merge_small_rooms", "mark_merged", "border_lengths"]


def border_lengths(labels: np.ndarray, region: np.ndarray, reach_cells: int = 0) -> dict[int, int]:
    """{room id: border} of ``region`` bool[H, W] with the other rooms of ``labels`` int[H, W].

    ``reach_cells`` 0: 4-adjacent cell pairs across the region's edge; > 0: the cells of each room within
    ``reach_cells`` (Chebyshev) of the region (for regions that touch no room directly)."""
    rows, cols = np.nonzero(region)
    if not len(rows):
        return {}
    pad = max(1, reach_cells)
    h, w = labels.shape
    r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, h)
    c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, w)
    lab, reg = labels[r0:r1, c0:c1], region[r0:r1, c0:c1]
    other = (lab > 0) & ~reg
    if reach_cells <= 0:   # 4-adjacent pairs: (region cell, neighbour cell) down, up, right, left
        pairs = ((reg[:-1] & other[1:], lab[1:]), (reg[1:] & other[:-1], lab[:-1]),
                 (reg[:, :-1] & other[:, 1:], lab[:, 1:]), (reg[:, 1:] & other[:, :-1], lab[:, :-1]))
        ids = np.concatenate([nb[m] for m, nb in pairs])
    else:
        near = ndimage.binary_dilation(reg, structure=np.ones((3, 3), bool), iterations=reach_cells)
        ids = lab[near & other]
    return {int(i): int(k) for i, k in zip(*np.unique(ids, return_counts=True))}


def merge_small_rooms(labels: np.ndarray, min_room_m2: float, cell_m: float = CELL_M,
                      reach_cells: int = 3, topo=None) -> np.ndarray:
    """int32[H, W]: ``labels`` int[H, W] (0 = no room) with every region under ``min_room_m2`` m2
    merged into its longest-border neighbour or dropped to 0 (module docstring); ``min_room_m2`` 0
    keeps everything. With ``topo`` (an object with a networkx ``graph`` whose nodes carry the
    ``label`` of :func:`final.final_labels`), the merged nodes are marked (:func:`mark_merged`)."""
    if not np.isfinite(min_room_m2) or min_room_m2 < 0:
        raise ValueError(f"runner.min_room_m2 must be a finite area >= 0 (m2), got {min_room_m2}")
    labels = np.asarray(labels).astype(np.int32, copy=True)
    min_cells = float(min_room_m2) / (float(cell_m) ** 2)
    merged: dict[int, int] = {}
    if min_cells <= 0 or not (labels > 0).any():
        return labels
    areas = np.bincount(labels.ravel(), minlength=int(labels.max()) + 1)
    areas[0] = 0
    while True:
        small = np.nonzero((areas > 0) & (areas < min_cells))[0]
        if not len(small):
            break
        i = int(min(small, key=lambda k: (areas[k], k)))
        region = labels == i
        border = border_lengths(labels, region) or border_lengths(labels, region, reach_cells)
        target = min(border, key=lambda k: (-border[k], k)) if border else 0
        labels[region] = target
        areas[target] += areas[i] if target else 0
        areas[i] = 0
        merged[i] = target
    if topo is not None and merged:
        mark_merged(topo, _resolve(merged))
    return labels


def _resolve(merged: dict[int, int]) -> dict[int, int]:
    """Chains of merges to their ends: {old id: the id its cells carry now, 0 = dropped}."""
    out = {}
    for i in merged:
        j = merged[i]
        while j in merged:
            j = merged[j]
        out[i] = j
    return out


def mark_merged(topo, merged: dict[int, int]) -> None:
    """Marks the topology nodes whose label region was merged: ``label`` None (they own no cells now)
    and ``merged_into`` the room id that holds their cells (0: dropped, no room), which
    :func:`outputs.topology_json` writes into ``topology.json``."""
    for _, d in topo.graph.nodes(data=True):
        lab = d.get("label")
        if lab in merged:
            d["label"] = None
            d["merged_into"] = int(merged[lab])
