"""Helpers shared by the offline segmenters: input checks, connected regions, wavefront region growing.

The segmenters follow ipa_room_segmentation (Bormann et al., ICRA 2016), which works on an 8-bit
map with free = 255 and everything else (walls, furniture, unknown) = 0, and finishes every method
by growing the room seeds into the remaining free pixels (its ``wavefrontRegionGrowing``).
"""

from __future__ import annotations

import cv2
import numpy as np
from skimage.segmentation import watershed

FREE, BLOCKED = np.uint8(255), np.uint8(0)


def check_free_map(free, resolution_m: float, who: str) -> np.ndarray:
    """Validate ``free bool[H, W]`` and the cell size; returns the uint8 map (255 free, 0 not)."""
    free = np.asarray(free)
    if free.ndim != 2:
        raise ValueError(f"{who}: expected a 2-D free-space mask [H, W], got shape {free.shape}")
    if free.dtype != bool:
        raise ValueError(f"{who}: expected a bool free-space mask, got dtype {free.dtype} "
                         "(threshold the map first: free = gray >= 250)")
    if min(free.shape) < 3:
        raise ValueError(f"{who}: map {free.shape} is too small (need at least 3x3)")
    if not (np.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"{who}: resolution_m must be a positive number of metres per cell, got {resolution_m}")
    return np.where(free, FREE, BLOCKED)


def components(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """8-connected components of ``mask bool[H, W]`` -> (labels int32[H, W], areas_px int64[N + 1]); label 0 = background."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    return labels, stats[:, cv2.CC_STAT_AREA].astype(np.int64)


def outer_regions(mask: np.ndarray, cell_m2: float):
    """Outer contours of ``mask bool[H, W]`` and their areas in m^2, measured as the source does.

    Area = polygon area of the outer contour minus the polygon areas of its holes (OpenCV
    ``contourArea`` on ``RETR_CCOMP`` contours), which is a little less than the pixel count.
    Returns (contours, outer indices int[N], areas_m2 float[N]).
    """
    contours, hierarchy = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return contours, np.zeros(0, np.int64), np.zeros(0)
    parent = hierarchy[0][:, 3]
    area = np.array([cv2.contourArea(c) for c in contours])
    outer = np.flatnonzero(parent == -1)
    holes = np.zeros(len(contours))
    np.add.at(holes, parent[parent >= 0], area[parent >= 0])
    return contours, outer, (area[outer] - holes[outer]) * cell_m2


def region_pixels(mask: np.ndarray, contours, indices, first_label: int = 1) -> np.ndarray:
    """int32[H, W]: the 8-connected pixels of ``mask`` inside outer contour ``indices[k]`` get first_label + k.

    Holes are not included. The source draws found rooms as filled contours, so a corridor ring
    found before the rooms it encloses paints a band around each of them in its own colour; here
    the holes are left to the wavefront growth, which reaches them from the nearest room through
    the free space.
    """
    comp, _ = components(mask)
    ids = [int(comp[contours[int(i)][0, 0, 1], contours[int(i)][0, 0, 0]]) for i in indices]
    lut = np.zeros(int(comp.max()) + 1, np.int32)
    lut[ids] = np.arange(first_label, first_label + len(ids), dtype=np.int32)
    return lut[comp]


def grow_labels(seeds: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Grow ``seeds int32[H, W]`` (0 = none) through the free pixels of ``free bool[H, W]``, 8-connected.

    Every free pixel reachable from a seed takes the label of the seed its wavefront reaches first
    (breadth-first flooding: a watershed on a flat image). Non-free pixels get 0.
    """
    seeds = np.where(free, seeds, 0).astype(np.int32)
    if not seeds.any():
        return seeds
    grown = watershed(np.zeros(seeds.shape, np.uint8), markers=seeds, mask=free, connectivity=2)
    return grown.astype(np.int32)


def relabel_in_raster_order(labels: np.ndarray) -> np.ndarray:
    """Renumber the positive labels 1..N in raster order of their first pixel (deterministic output)."""
    flat = labels.ravel()
    ids, first = np.unique(flat, return_index=True)
    keep = ids > 0
    ids, first = ids[keep], first[keep]
    order = ids[np.argsort(first)]
    lut = np.zeros(int(flat.max(initial=0)) + 1, np.int32)
    lut[order] = np.arange(1, len(order) + 1, dtype=np.int32)
    return lut[np.maximum(labels, 0)] * (labels > 0)
