"""Voronoi room segmentation (Bormann et al., ICRA 2016, Sec. III-C; ipa_room_segmentation).

1. Graph: the generalised Voronoi diagram of the free space (here its discrete medial axis), kept only
   inside the opened free space eroded by 2 cells; spurs are pruned back to the branching nodes (pixels with > 2 graph neighbours).
2. Critical points: the graph is walked in raster order; from each unvisited graph pixel a
   neighbourhood of about ``neighborhood_index / d`` graph pixels is collected (d = distance to the
   nearest obstacle, so narrow places get large neighbourhoods), at most ``max_iterations`` rings;
   its pixel nearest to an obstacle is a critical point. Collected pixels are not visited again.
3. Cut lines: from each critical point to its nearest boundary pixel and to the nearest boundary
   pixel farther than d from the first one. Of two critical points closer than
   ``min_critical_point_distance_factor * d``, the one with the smaller angle between its two lines is
   dropped (equal angles: the longer line, ties by order). Kept lines are drawn 2 cells wide.
4. Segments: the 8-connected free regions between cut lines with area in [lower_m2, upper_m2], grown
   back into the free space, then merged by the rules of ``_voronoi_merge``.

Defaults are the package's: neighborhood_index 280, max_iterations 150, min distance factor 0.5,
max_area_for_merging 12.5 m^2, area window 0.1 - 1e6 m^2.
Deviations: the graph is the medial axis (skimage) instead of OpenCV's Delaunay-based Voronoi facets
(a thinning skeleton is not used: it loses the branch nodes of convex rooms), and spurs are
pruned to convergence instead of 100 raster passes; a critical point without a valid second basis
point draws no line (the source then uses an arbitrary contour point).
"""

from __future__ import annotations

import cv2
import numpy as np
from skimage.morphology import medial_axis

from roomseg_jax.baselines._regions import check_free_map, components, grow_labels, relabel_in_raster_order
from roomseg_jax.baselines._voronoi_merge import merge_segments

__all__ = ["segment", "voronoi_graph", "critical_points", "cut_lines"]

_K3 = np.ones((3, 3), np.uint8)
_RING = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], np.float32)


def _neighbour_count(mask: np.ndarray) -> np.ndarray:
    return cv2.filter2D(mask.astype(np.uint8), cv2.CV_16S, _RING, borderType=cv2.BORDER_CONSTANT)


def voronoi_graph(work: np.ndarray) -> np.ndarray:
    """bool[H, W] pruned generalised Voronoi graph of ``work uint8[H, W]`` (255 free, 0 not)."""
    opened = cv2.dilate(cv2.erode(work, _K3), _K3)  # the source's "closing" of the free space
    inner = cv2.erode(opened, _K3, iterations=2) > 0  # graph only away from the boundary
    graph = medial_axis(work > 0, rng=0) & inner  # seeded: skimage breaks ties at random
    nodes = graph & (_neighbour_count(graph) > 2)
    while True:  # prune spurs down to the nodes
        ends = graph & (_neighbour_count(graph) <= 1) & ~nodes
        if not ends.any():
            return graph
        graph &= ~ends


def critical_points(graph: np.ndarray, dist: np.ndarray, neighborhood_index: int = 280,
                    max_iterations: int = 150) -> np.ndarray:
    """int64[P, 2] (row, col) critical points: the obstacle-nearest pixel of each graph neighbourhood."""
    open_px = graph.copy()
    h, w = graph.shape
    points = []
    for r0, c0 in zip(*np.nonzero(graph)):
        if not open_px[r0, c0]:
            continue
        eps = neighborhood_index // max(int(dist[r0, c0]), 1)
        hood, frontier, count, rings = [(r0, c0)], [(r0, c0)], 0, 0
        while True:
            rings += 1
            found = []
            for r, c in frontier:
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        rr, cc = r + dr, c + dc
                        if (dr or dc) and 0 <= rr < h and 0 <= cc < w and open_px[rr, cc] and (rr, cc) != (r0, c0):
                            count += 1  # the source counts a pixel once per neighbour that finds it
                            found.append((rr, cc))
            found = list(dict.fromkeys(found))
            for p in found:
                open_px[p] = False
            if found:
                open_px[r0, c0] = False
            hood += found
            frontier = found
            if not found or not (count <= eps and rings < max_iterations):  # nothing left: same result, sooner
                break
        hood_d = np.array([dist[p] for p in hood])
        best = hood[0] if hood_d[0] == hood_d.min() else min(p for p, d in zip(hood, hood_d) if d == hood_d.min())
        points.append(best)
    return np.array(points, np.int64).reshape(-1, 2)


def cut_lines(work: np.ndarray, points: np.ndarray, dist: np.ndarray, min_distance_factor: float = 0.5):
    """Cut lines of the critical points -> list of (point, basis_1, basis_2) in (row, col), the dropped ones removed."""
    contours, _ = cv2.findContours(work.copy(), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if not contours or len(points) == 0:
        return []
    boundary = np.concatenate([c.reshape(-1, 2)[:, ::-1] for c in contours]).astype(np.float64)  # (row, col)
    cand = []
    for p in points:
        vec = boundary - p
        d = np.hypot(vec[:, 0], vec[:, 1])
        i1 = int(np.argmin(d))
        far = (d > d[i1]) & (np.hypot(*(boundary - boundary[i1]).T) > dist[tuple(p)])
        if not far.any():
            continue
        i2 = int(np.flatnonzero(far)[np.argmin(d[far])])
        cos = np.dot(vec[i1], vec[i2]) / (d[i1] * d[i2])
        cand.append((p, boundary[i1], boundary[i2], np.degrees(np.arccos(np.clip(cos, -1, 1))), d[i1] + d[i2]))
    keep = []
    pts = np.array([c[0] for c in cand], np.float64).reshape(-1, 2)
    for i, (p, b1, b2, angle, length) in enumerate(cand):
        close = np.hypot(*(pts - p).T) < int(dist[tuple(p)]) * min_distance_factor
        close[i] = False
        beaten = any(angle < cand[j][3] or (angle == cand[j][3] and length > cand[j][4] and (cand[j][4] > 3 or i > j))
                     for j in np.flatnonzero(close))
        if not beaten:
            keep.append((p, b1, b2))
    return keep


def segment(occupancy_free, resolution_m: float = 0.05, *, lower_m2: float = 0.1, upper_m2: float = 1e6,
            neighborhood_index: int = 280, max_iterations: int = 150, min_critical_point_distance_factor: float = 0.5,
            max_area_for_merging: float = 12.5) -> np.ndarray:
    """Segment a map into rooms along Voronoi critical lines, then merge.

    Args:
      occupancy_free: bool[H, W], True = free cell; walls, furniture and unknown are False.
      resolution_m: cell size in metres.
      lower_m2, upper_m2: area window (m^2) of a region between cut lines to seed a segment.
      neighborhood_index, max_iterations, min_critical_point_distance_factor: critical-point search (cells).
      max_area_for_merging: m^2, rule a) of the merging.
    Returns:
      int32[H, W] room labels 1..N in raster order, 0 = no room.
    """
    work = check_free_map(occupancy_free, resolution_m, "voronoi.segment")
    dist = cv2.convertScaleAbs(cv2.distanceTransform(work, cv2.DIST_L2, 5))
    graph = voronoi_graph(work)
    points = critical_points(graph, dist, neighborhood_index, max_iterations)
    cut = work.copy()
    for p, b1, b2 in cut_lines(work, points, dist, min_critical_point_distance_factor):
        for b in (b1, b2):
            cv2.line(cut, (int(p[1]), int(p[0])), (int(b[1]), int(b[0])), 0, 2)
    labels, areas_px = components(cut > 0)
    area_m2 = areas_px * float(resolution_m) ** 2
    ok = (area_m2 >= lower_m2) & (area_m2 <= upper_m2)
    ok[0] = False
    seeds = np.where(ok[labels], labels, 0).astype(np.int32)
    grown = grow_labels(seeds, np.asarray(occupancy_free))
    merged = merge_segments(grown, float(resolution_m) ** 2, max_area_for_merging)
    return relabel_in_raster_order(merged)
