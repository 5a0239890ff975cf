"""``GridMap``: one occupancy map on its own grid (free cells, resolution, map_server origin), and its
resampling to the project's 5 cm working grid and back.

Frame (map_server's, as ``explore.types.MapFrame``): ``origin_xy`` (metres) is the lower-left corner
of cell (H-1, 0); cell (r, c) spans x in [ox + c res, ox + (c+1) res], y in [oy + (H-r-1) res,
oy + (H-r) res]. Rows grow downward, y upward.

Resampling (``working``): to a finer working grid each input cell becomes the working cells whose
centres fall in it (nearest neighbour); to a coarser one a working cell is free only when every input
cell whose centre falls in it is free, so that a wall one input cell thin stays closed (nearest
neighbour would drop half of such walls and join the rooms behind them). ``to_input`` gives each input
cell the label of the working cell its centre falls in; input free cells that fell into a blocked
working cell (beside a wall) take the nearest label within one working cell.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

# the project's working cell (``sim.scene.CELL_M``, which imports jax; tests/test_map_loading.py checks
# that the two agree)
WORKING_CELL_M = 0.05


@dataclasses.dataclass(frozen=True, eq=False)
class GridMap:
    """A complete map: ``free`` bool[H, W] (cells a robot may stand on), ``resolution`` metres per
    cell, ``origin_xy`` (x, y) metres of the lower-left corner; optional ``occupied`` bool[H, W]
    (known obstacles; the rest of the non-free cells is unknown; None: every non-free cell),
    ``furniture`` bool[H, W] (obstacles only in an ipa furnished map), ``gt`` int32[H, W] (ground-truth
    rooms, 0 = none), ``fill`` ("rooms" where the ground truth counts furniture as room, the ipa maps;
    else "free"), ``source`` (the spec it was read from) and ``kind`` (ipa | ros | rose2 | occupancy |
    bag)."""

    free: np.ndarray
    resolution: float = WORKING_CELL_M
    origin_xy: tuple[float, float] = (0.0, 0.0)
    occupied: np.ndarray | None = None
    furniture: np.ndarray | None = None
    gt: np.ndarray | None = None
    fill: str = "free"
    source: str = "map"
    kind: str = "ipa"

    def __post_init__(self):
        free = np.asarray(self.free)
        if free.ndim != 2 or free.dtype != bool:
            raise ValueError(f"{self.source}: free must be a 2-D bool array, got {free.dtype} {free.shape}")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"{self.source}: resolution must be a positive number of metres per cell, "
                             f"got {self.resolution}")
        for name in ("occupied", "furniture", "gt"):
            a = getattr(self, name)
            if a is not None and np.shape(a) != free.shape:
                raise ValueError(f"{self.source}: {name} is {np.shape(a)} but the map is {free.shape}: "
                                 "they must be the same size")
        if not free.any():
            raise ValueError(f"{self.source}: the map has no free cell")
        object.__setattr__(self, "origin_xy", tuple(float(v) for v in self.origin_xy))

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.free.shape)

    @property
    def obstacle(self) -> np.ndarray:
        """bool[H, W]: known obstacles (every non-free cell where the format tells no unknown)."""
        return ~self.free if self.occupied is None else np.asarray(self.occupied, bool)

    # ------------------------------------------------------------------ frame
    def to_xy(self, rc) -> np.ndarray:
        """(row, col) cell coordinates (continuous, [..., 2]) -> map-frame (x, y) metres [..., 2]."""
        rc = np.asarray(rc, np.float64)
        x = self.origin_xy[0] + rc[..., 1] * self.resolution
        y = self.origin_xy[1] + (self.shape[0] - rc[..., 0]) * self.resolution
        return np.stack([x, y], -1)

    def to_rc(self, xy) -> np.ndarray:
        """Map-frame (x, y) metres [..., 2] -> continuous (row, col) cells [..., 2]; cell
        ``floor(rc)``."""
        xy = np.asarray(xy, np.float64)
        col = (xy[..., 0] - self.origin_xy[0]) / self.resolution
        row = self.shape[0] - (xy[..., 1] - self.origin_xy[1]) / self.resolution
        return np.stack([row, col], -1)

    # ------------------------------------------------------------------ resampling
    def working_shape(self) -> tuple[int, int]:
        s = self.resolution / WORKING_CELL_M
        return max(1, round(self.shape[0] * s)), max(1, round(self.shape[1] * s))

    def working(self) -> "GridMap":
        """The same map on the 5 cm working grid (itself when it is on it already)."""
        if abs(self.resolution - WORKING_CELL_M) < 1e-9:
            return self
        (H, W), (h, w) = self.shape, self.working_shape()
        r, c = _centres_in(h, H), _centres_in(w, W)       # the input cell under each working centre

        def pick(a):
            return np.asarray(a)[r[:, None], c[None, :]]
        if self.resolution < WORKING_CELL_M:     # coarser: free only where every input cell is free
            idx = (_centres_in(H, h)[:, None] * w + _centres_in(W, w)[None, :]).ravel()

            def count(mask):
                return np.bincount(idx, np.asarray(mask, bool).ravel(), h * w).reshape(h, w)
            free = count(~self.free) == 0
            occupied = None if self.occupied is None else count(self.occupied) > 0
            furniture = None if self.furniture is None else (count(self.furniture) > 0) & free
        else:                                    # finer: nearest neighbour
            free = pick(self.free)
            occupied = None if self.occupied is None else pick(self.occupied)
            furniture = None if self.furniture is None else pick(self.furniture)
        gt = None if self.gt is None else pick(self.gt).astype(np.int32)
        return dataclasses.replace(self, free=free, resolution=WORKING_CELL_M, occupied=occupied,
                                   furniture=furniture, gt=gt)

    def to_input(self, labels: np.ndarray) -> np.ndarray:
        """int32[H, W] on this map's grid from ``labels`` int[h, w] on its working grid."""
        labels = np.asarray(labels)
        if labels.shape != self.working_shape():
            raise ValueError(f"{self.source}: labels are {labels.shape} but the working grid is "
                             f"{self.working_shape()}")
        if labels.shape == self.shape:
            return labels.astype(np.int32)
        rows, cols = _centres_in(self.shape[0], labels.shape[0]), _centres_in(self.shape[1], labels.shape[1])
        out = labels[rows[:, None], cols[None, :]].astype(np.int32)
        lost = self.free & (out == 0)
        if lost.any() and (out > 0).any():
            reach = max(1.0, WORKING_CELL_M / self.resolution)
            dist, (ri, ci) = ndimage.distance_transform_edt(out == 0, return_indices=True)
            take = lost & (dist <= reach)
            out[take] = out[ri[take], ci[take]]
        return out

    def scene(self, seed: int = 0, frames: str = "gt"):
        """The embedded world's ``Scene`` of this map on the working grid (``sim.maps_io.extrude``: walls,
        furniture, door frames on the ground truth's narrow cuts, or with ``frames="geometry"`` at the
        map's own gaps); imports jax."""
        from roomseg_jax.sim.maps_io import extrude
        w = self.working()
        return extrude(w.free, w.furniture, w.gt, seed=seed, origin_m=self.origin_xy, name=self.source,
                       frames=frames)


def _centres_in(n_from: int, n_to: int) -> np.ndarray:
    """int64[n_from]: for each cell of an axis of ``n_from`` cells, the cell of the same axis cut into
    ``n_to`` cells that its centre falls in."""
    return np.minimum(((np.arange(n_from) + 0.5) * n_to / n_from).astype(np.int64), n_to - 1)


__all__ = ["GridMap", "WORKING_CELL_M"]
