"""``nav_msgs/OccupancyGrid`` values: -1 unknown, 0..100 occupancy probability in percent.

The thresholds are map_server's (``free_thresh`` 0.196, ``occupied_thresh`` 0.65, the defaults of
its YAML; ``sim.image_io.ros_free`` applies the same ``free_thresh`` to an image): a cell is free
where 0 <= v < 100 x free_thresh, occupied where v > 100 x occupied_thresh, unknown otherwise (-1 and
the values between). Free cells are where a robot may stand; occupied and unknown are both walls to
the segmenters and the embedded world, so an OccupancyGrid and the PGM ``map_saver`` writes of it
(254 free, 0 occupied, 205 unknown) give the same free cells.

Row order: an OccupancyGrid's ``data`` starts at the origin cell, the lower-left, and its rows run
upward (+y); the project's grids (and images, and ``.npy`` occupancy files) have row 0 at the top.
:func:`grid_rows` flips the message's rows into the project's order.
"""

from __future__ import annotations

import numpy as np

from roomseg_jax.sim.image_io import ROS_FREE_THRESH

UNKNOWN = -1
ROS_OCCUPIED_THRESH = 0.65   # map_server's default occupied_thresh


def cells(values, free_thresh: float = ROS_FREE_THRESH, occupied_thresh: float = ROS_OCCUPIED_THRESH,
          what: str = "occupancy grid") -> tuple[np.ndarray, np.ndarray]:
    """(free, occupied) bool[H, W] of ``values`` int[H, W] (-1 unknown, 0..100). ValueError naming
    ``what`` for another dtype, shape or value."""
    v = np.asarray(values)
    if v.ndim != 2 or not np.issubdtype(v.dtype, np.integer):
        raise ValueError(f"{what}: expected a 2-D integer array of occupancy values (-1 unknown, 0..100), "
                         f"got {v.dtype} {v.shape}")
    bad = (v != UNKNOWN) & ((v < 0) | (v > 100))
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ValueError(f"{what}: value {int(v[r, c])} at row {r}, col {c}; expected -1 (unknown) or 0..100 "
                         f"({int(bad.sum())} such cells)")
    v = v.astype(np.int16)
    return (v >= 0) & (v < 100.0 * free_thresh), v > 100.0 * occupied_thresh


def grid_rows(data, height: int, width: int, what: str = "OccupancyGrid") -> np.ndarray:
    """int8[height, width] in the project's row order (row 0 at the top) of an OccupancyGrid's flat
    ``data`` (row 0 at the origin, the bottom)."""
    data = np.asarray(data).astype(np.int8, copy=False)
    if data.size != height * width:
        raise ValueError(f"{what}: data holds {data.size} cells but info says {width} x {height} = "
                         f"{width * height}")
    return np.flipud(data.reshape(height, width))


__all__ = ["UNKNOWN", "ROS_OCCUPIED_THRESH", "cells", "grid_rows"]
