"""Distance-transform room segmentation (Bormann et al., ICRA 2016, Sec. III-B; ipa_room_segmentation).

The free space is eroded once (3x3), its Euclidean distance transform is rounded to 8 bits, and the
map is thresholded at every level t = 255 .. 1 (cells with distance > t). The threshold whose
8-connected regions hold the most regions with an area in [``lower_m2``, ``upper_m2``] wins (ties go
to the lower threshold, as in the source, which keeps the last maximum of a descending sweep). Those
regions are the room seeds, grown back into the free space by a wavefront.

Defaults are the package's: room areas 0.35 - 163 m^2, measured as the source does on the
thresholded region (outer contour polygon area minus its holes, ``_regions.outer_regions``).
Deviation: a found room seeds only its own pixels; its holes are reached by the growth (the source
paints filled contours, so a corridor ring found before the rooms inside it keeps a band around each).
"""

from __future__ import annotations

import cv2
import numpy as np

from roomseg_jax.baselines._regions import (check_free_map, grow_labels, outer_regions, region_pixels,
                                            relabel_in_raster_order)

__all__ = ["segment", "distance_levels"]


def distance_levels(work: np.ndarray) -> np.ndarray:
    """uint8[H, W] distance (cells) of each free cell of the once-eroded map to the nearest non-free cell, rounded."""
    eroded = cv2.erode(work, np.ones((3, 3), np.uint8))
    dist = cv2.distanceTransform(eroded, cv2.DIST_L2, 5)
    return cv2.convertScaleAbs(dist)  # round and saturate at 255, as the source does


def segment(occupancy_free, resolution_m: float = 0.05, *, lower_m2: float = 0.35, upper_m2: float = 163.0) -> np.ndarray:
    """Segment a map into rooms by a sweep over distance-transform thresholds.

    Args:
      occupancy_free: bool[H, W], True = free cell; walls, furniture and unknown are False.
      resolution_m: cell size in metres.
      lower_m2, upper_m2: area window (m^2, inclusive) of a thresholded region to count as a room.
    Returns:
      int32[H, W] room labels 1..N in raster order, 0 = no room.
    """
    work = check_free_map(occupancy_free, resolution_m, "distance.segment")
    if not lower_m2 <= upper_m2:
        raise ValueError(f"distance.segment: need lower_m2 <= upper_m2, got {lower_m2} and {upper_m2}")
    levels = distance_levels(work)
    cell_m2 = float(resolution_m) ** 2
    best_count, best_seeds = 0, np.zeros(work.shape, np.int32)
    for t in range(int(levels.max()) - 1, 0, -1):  # thresholds at or above the maximum give no region
        contours, outer, area_m2 = outer_regions(levels > t, cell_m2)
        rooms = outer[(area_m2 >= lower_m2) & (area_m2 <= upper_m2)]
        if len(rooms) >= best_count and len(rooms) > 0:
            best_count, best_seeds = len(rooms), region_pixels(levels > t, contours, rooms)
    return relabel_in_raster_order(grow_labels(best_seeds, np.asarray(occupancy_free)))
