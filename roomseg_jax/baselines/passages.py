"""The project's own offline segmenter: door and passage cuts on a complete map (``explore.rooms.passages``).

A door is geometrically a narrow passage between two wall ends, so on a complete occupancy map the
passage rule finds both: every 8-connected free component is cut where free space narrows between
two walls, clearly narrower than the space beyond (``explore.rooms.passages.split_region``). The active
method applies the same rule online to its wall-only map; here the map given is used as it is (a
furnished map's furniture narrows rooms, so a plain or wall-only map gives the better result).
"""

from __future__ import annotations

import numpy as np

from roomseg_jax.baselines._regions import check_free_map, relabel_in_raster_order
from roomseg_jax.explore.rooms import passages as ps
from roomseg_jax.sim.scene import CELL_M


def segment(occupancy_free: np.ndarray, resolution_m: float = CELL_M, **params) -> np.ndarray:
    """int32[H, W] rooms of ``occupancy_free`` bool[H, W] (0 = no room); ``params``: fields of
    ``explore.rooms.passages.PassageParams`` (metres). The map must be at the project's 0.05 m per cell."""
    check_free_map(occupancy_free, resolution_m, "passages.segment")
    if abs(resolution_m - CELL_M) > 1e-9:
        raise ValueError(f"passages.segment: resolution_m must be {CELL_M} (the passage widths are in "
                         f"metres on the project's grid), got {resolution_m}")
    return relabel_in_raster_order(ps.segment(np.asarray(occupancy_free), resolution_m, **params)).astype(np.int32)
