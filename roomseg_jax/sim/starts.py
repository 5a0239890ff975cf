"""Seeded start poses for episodes on a scene's passable cells, where the robot can drive.

The robot is a disk (``EnvParams.robot_radius_m``, 0.18 m = 3.6 cells): a cell it can stand on is a
passable cell whose disk touches no obstacle cell (``sim.env.collides`` at the cell's centre), i.e.
the passable mask eroded by the disk (:func:`drivable`). Where it can drive: the 8-connected
components of the passable mask eroded by the disk less half a cell's diagonal
(:func:`reach_components`), since the robot moves in continuous positions, not cell centres, and
squeezes through a gap just its width. Starts are drawn on cells where it fits in the largest such
component; a passable component alone may hold pockets (a room past a gap narrower than the robot)
that it cannot leave. An explicit start in such a pocket is refused with a message
(:func:`check_start_reach`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from roomseg_jax.sim.scene import CELL_M

ROBOT_RADIUS_CELLS = 0.18 / CELL_M   # sim.env.EnvParams.robot_radius_m (checked in tests/test_starts.py)
_EIGHT = np.ones((3, 3), bool)


def robot_footprint(radius_cells: float = ROBOT_RADIUS_CELLS) -> np.ndarray:
    """bool[2k+1, 2k+1]: the cells a robot disk at the centre of the middle cell overlaps (the nearest
    point of each cell closer than the radius, as ``sim.env.collides``)."""
    k = int(math.ceil(radius_cells)) + 1
    off = np.arange(-k, k + 1)
    d = np.maximum(np.abs(off) - 0.5, 0.0)
    return d[:, None] ** 2 + d[None, :] ** 2 < radius_cells ** 2


def drivable(passable: np.ndarray, radius_cells: float = ROBOT_RADIUS_CELLS) -> np.ndarray:
    """bool[H, W]: the cells of ``passable`` bool[H, W] where the robot disk fits (off the grid blocks)."""
    return ndimage.binary_erosion(passable, robot_footprint(radius_cells), border_value=0)


def reach_components(passable: np.ndarray, radius_cells: float = ROBOT_RADIUS_CELLS):
    """(labels int32[H, W], cells per label int[n + 1]): the 8-connected components of the cells where
    the robot disk fits at some position within the cell (:func:`drivable` with the radius less half a
    cell's diagonal), i.e. the parts of the map the robot can move between."""
    lab, n = ndimage.label(drivable(passable, max(radius_cells - math.sqrt(0.5), 0.0)), structure=_EIGHT)
    return lab, np.bincount(lab.ravel(), minlength=n + 1)


def sample_starts(passable: np.ndarray, k: int, seed: int, clearance_cells: float = 7.0,
                  radius_cells: float = ROBOT_RADIUS_CELLS) -> np.ndarray:
    """float32[k, 3] (row, col, heading): seeded starts where the robot can drive, more than
    ``clearance_cells`` from the edge of the free space where such cells exist.

    The draw is the one of the largest 8-connected component of ``passable`` bool[H, W]; a pick that
    falls where the robot disk of ``radius_cells`` does not fit (:func:`drivable`) or outside the
    largest part of the map it can move in (:func:`reach_components`: a pocket past a gap narrower
    than the robot) is drawn again among the picks that do not. Starts that were drivable before
    this rule are the same, so are their episodes."""
    passable = np.asarray(passable, bool)
    lab, n = ndimage.label(passable, structure=_EIGHT)
    if n == 0:
        raise ValueError("the map has no free cell to start from")
    rlab, sizes = reach_components(passable, radius_cells)
    fits = drivable(passable, radius_cells) & (rlab == int(np.argmax(sizes[1:])) + 1) & (rlab > 0)
    if not fits.any():
        raise ValueError(f"the map has no place where the robot (radius {radius_cells * CELL_M:.2f} m) fits")
    big = lab == (np.argmax(np.bincount(lab.ravel())[1:]) + 1)
    ok = big & (ndimage.distance_transform_edt(big) > clearance_cells)
    cells = np.argwhere(ok if ok.any() else big)
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(cells), size=k, replace=len(cells) < k)
    heading = rng.uniform(-np.pi, np.pi, size=k)
    good = fits[cells[:, 0], cells[:, 1]]
    if not good.any():   # the free component's clear cells are all out of the robot's reach
        ok = fits & (ndimage.distance_transform_edt(passable) > clearance_cells)
        cells = np.argwhere(ok if ok.any() else fits)
        idx = rng.choice(len(cells), size=k, replace=len(cells) < k)
        good = np.ones(len(cells), bool)
    for j in np.flatnonzero(~good[idx]):
        rest = np.setdiff1d(np.flatnonzero(good), idx)
        idx[j] = rng.choice(rest if len(rest) else np.flatnonzero(good))
    pick = cells[idx]
    return np.concatenate([pick + 0.5, heading[:, None]], 1).astype(np.float32)


def check_start_reach(passable: np.ndarray, starts: np.ndarray, radius_cells: float = ROBOT_RADIUS_CELLS,
                      min_share: float = 0.25, to_xy=None) -> None:
    """Raises ValueError when a start (row, col, heading) lies in a pocket the robot cannot leave: its
    part of the map (:func:`reach_components`; any such cell within 2 cells) holds less than
    ``min_share`` of the largest one, or the robot fits nowhere near it. Why: an episode from such a
    pocket sees the pocket and ends with a tiny coverage (docs/DECISIONS.md 6.11). ``to_xy(rc) -> [x, y]`` (optional): the
    message gives the start in map metres."""
    lab, sizes = reach_components(passable, radius_cells)
    if len(sizes) < 2:
        raise ValueError(f"the robot (radius {radius_cells * CELL_M:.2f} m) fits nowhere on the map")
    largest = int(sizes[1:].max())
    for i, (r, c, _) in enumerate(np.asarray(starts, np.float64)):
        r0, c0 = int(math.floor(r)), int(math.floor(c))
        win = lab[max(r0 - 2, 0):r0 + 3, max(c0 - 2, 0):c0 + 3]
        ids = np.unique(win[win > 0])
        size = int(sizes[ids].max()) if len(ids) else 0
        if size < min_share * largest:
            where = f"start {i} at cell ({r:.1f}, {c:.1f})"
            if to_xy is not None:
                x, y = to_xy([r, c])
                where = f"start {i} at ({x:.2f}, {y:.2f}) m"
            if size == 0:
                raise ValueError(f"{where}: the robot (radius {radius_cells * CELL_M:.2f} m) has no room to "
                                 "move there (a gap narrower than the robot all round)")
            raise ValueError(f"{where} is in a pocket of {size * CELL_M ** 2:.1f} m2 that the robot (radius "
                             f"{radius_cells * CELL_M:.2f} m) cannot leave; the largest area it can drive "
                             f"through is {largest * CELL_M ** 2:.1f} m2 (--starts K samples there)")


def spread_starts(passable: np.ndarray, k: int, seed: int, clearance_cells: float = 7.0,
                  radius_cells: float = ROBOT_RADIUS_CELLS) -> np.ndarray:
    """float32[k, 3] (row, col, heading): ``k`` starts spread evenly over the largest part of
    ``passable`` bool[H, W] the robot can drive in (issue 40's start sweep): seeded farthest-point
    sampling (straight-line distance) over the cells where the robot disk of ``radius_cells`` fits
    in that part (:func:`reach_components`, :func:`drivable`), more than ``clearance_cells`` from the
    edge of the free space where such cells exist. The first start is a seeded draw, each next one
    the cell farthest from those chosen (ties: the first in row-major order); headings are seeded draws."""
    passable = np.asarray(passable, bool)
    rlab, sizes = reach_components(passable, radius_cells)
    if len(sizes) < 2:
        raise ValueError(f"the map has no place where the robot (radius {radius_cells * CELL_M:.2f} m) fits")
    fits = drivable(passable, radius_cells) & (rlab == int(np.argmax(sizes[1:])) + 1)
    clear = fits & (ndimage.distance_transform_edt(passable) > clearance_cells)
    cells = np.argwhere(clear if clear.any() else fits).astype(np.float64)
    rng = np.random.default_rng(seed)
    pick = [int(rng.integers(len(cells)))]
    d = np.hypot(*(cells - cells[pick[0]]).T)
    for _ in range(1, k):
        pick.append(int(np.argmax(d)))
        d = np.minimum(d, np.hypot(*(cells - cells[pick[-1]]).T))
    heading = rng.uniform(-np.pi, np.pi, size=k)
    return np.concatenate([cells[pick] + 0.5, heading[:, None]], 1).astype(np.float32)
