"""Morphological room segmentation (Bormann et al., ICRA 2016, Sec. III-A; ipa_room_segmentation).

The free space is eroded one pixel (3x3) at a time. After each erosion, every 8-connected region
whose area lies strictly between ``lower_m2`` and ``upper_m2`` is taken as a room seed and removed
from the working map, so it cannot be found again. After ``iterations`` erosions the seeds are grown
back into the free space by a wavefront (``_regions.grow_labels``).

Defaults are the package's: 73 erosions, room areas 0.8 - 47 m^2, measured as the source does on
the eroded region (outer contour polygon area minus its holes, ``_regions.outer_regions``).
Deviation: a found room seeds only its own pixels; its holes are reached by the growth (the source
paints filled contours, so a corridor ring found before the rooms inside it keeps a band around each).
"""

from __future__ import annotations

import cv2
import numpy as np

from roomseg_jax.baselines._regions import (check_free_map, grow_labels, outer_regions, region_pixels,
                                            relabel_in_raster_order)

__all__ = ["segment"]


def segment(occupancy_free, resolution_m: float = 0.05, *, lower_m2: float = 0.8, upper_m2: float = 47.0,
            iterations: int = 73) -> np.ndarray:
    """Segment a map into rooms by erosion.

    Args:
      occupancy_free: bool[H, W], True = free (known free) cell; walls, furniture and unknown are False.
      resolution_m: cell size in metres.
      lower_m2, upper_m2: area window (m^2) of an eroded region to count as a room.
      iterations: number of 3x3 erosions.
    Returns:
      int32[H, W] room labels 1..N in raster order, 0 = no room (non-free or unreached).
    """
    work = check_free_map(occupancy_free, resolution_m, "morphological.segment")
    if not lower_m2 < upper_m2:
        raise ValueError(f"morphological.segment: need lower_m2 < upper_m2, got {lower_m2} and {upper_m2}")
    cell_m2 = float(resolution_m) ** 2
    seeds = np.zeros(work.shape, np.int32)
    n_rooms = 0
    for _ in range(int(iterations)):
        work = cv2.erode(work, np.ones((3, 3), np.uint8))  # border counts as free, as in cv::erode
        contours, outer, area_m2 = outer_regions(work > 0, cell_m2)
        rooms = outer[(area_m2 > lower_m2) & (area_m2 < upper_m2)]
        if len(rooms) == 0:
            continue
        new = region_pixels(work > 0, contours, rooms, n_rooms + 1)
        seeds = np.where(new > 0, new, seeds)
        work[new > 0] = 0  # a found room is not looked at again (rooms inside its holes still are)
        n_rooms += len(rooms)
    return relabel_in_raster_order(grow_labels(seeds, np.asarray(occupancy_free)))
