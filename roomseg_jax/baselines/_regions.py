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
