"""Robot-built maps: a clean occupancy map turned into what a robot's SLAM saves (issue 41).

``degrade(free, level, seed, furniture=, gt=)`` returns a :class:`RobotMap` in map_server's trinary
values (254 free, 205 unknown, 0 occupied), so every ipa reader takes it (free = gray >= 250).
The defects, as seen on robot-built maps (``../shared/notes/robot_built_maps.md``), applied in this
order on the rotated grid:

1. rotation of the whole map by a few degrees (nearest neighbour; the ground truth and the
   furniture turn with it, so they stay consistent cell for cell);
2. walls become a band of at most ``WALL_BAND`` cells beside the free space; deeper non-free cells
   (inside thick walls, outside the building) are unknown, as a laser never sees them;
3. ragged edges: wall bumps of one cell into the free space along stretches of a smooth random field;
4. doubled edges: in a few windows the wall band is copied again 2-3 cells into the room (two passes
   whose poses disagree by a little);
5. wall gaps of 0.2-1.5 m: glass (free, and on an outer wall a fan of laser rays into the unknown
   beyond) or stretches never seen (unknown);
6. speckle: clusters of 1-4 false obstacle cells in free space, and holes of 1-3 cells in walls;
7. unknown patches inside rooms (0.2-0.8 m in radius);
8. furnished variant only: furniture occupied, with its scan shadow (the free cells behind it on
   one side, 0.1-0.3 m per level) unknown.

Level 0 is the identity (the free space, furniture and ground truth as given); levels 1-3 scale the
rates in :data:`LEVELS`. Level 2 is the one chosen as SLAM-like (docs/DECISIONS.md 1.8).
Same (map, level, seed) -> the same map bit for bit: each defect draws from its own child of
``SeedSequence([seed, level])``. NumPy / SciPy only (a host-side map model, no kernel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from roomseg_jax.sim.grid import CELL_M

__all__ = ["FREE", "UNKNOWN", "OCCUPIED", "LEVELS", "SLAM_LEVEL", "MAX_LEVEL", "RobotMap", "RobotMapLevel",
           "degrade", "check_level"]

FREE, UNKNOWN, OCCUPIED = 254, 205, 0      # map_server trinary values
WALL_BAND = 2                              # cells of wall a laser sees beside the free space
_EIGHT = np.ones((3, 3), bool)


@dataclass(frozen=True)
class RobotMapLevel:
    """Rates of one level. Densities per 100 m of wall (``*_per_100m``) or per 100 m^2 of free space
    (``*_per_100m2``); lengths in metres; ``max_angle_deg`` bounds the uniform rotation."""

    max_angle_deg: float
    ragged_share: float          # share of the wall edge with one-cell bumps
    doubled_per_100m: float      # windows of a doubled wall edge
    gaps_per_100m: float         # glass / unseen stretches, 0.2-1.5 m
    speckle_per_100m2: float     # false obstacle clusters in free space
    holes_per_100m: float        # 1-3 cell holes in walls
    unknown_per_100m2: float     # unknown patches inside rooms
    shadow_m: float              # depth of a furniture scan shadow


LEVELS = {
    1: RobotMapLevel(1.0, 0.05, 1.0, 1.0, 10.0, 4.0, 0.5, 0.10),
    2: RobotMapLevel(2.5, 0.12, 2.5, 2.5, 25.0, 10.0, 1.5, 0.20),
    3: RobotMapLevel(5.0, 0.25, 5.0, 5.0, 60.0, 25.0, 3.0, 0.30),
}
MAX_LEVEL = max(LEVELS)
SLAM_LEVEL = 2
_DEFECTS = ("rotation", "ragged", "doubled", "gaps", "speckle", "holes", "unknown", "shadows")


@dataclass(frozen=True)
class RobotMap:
    """A degraded map. ``plain`` / ``furnished`` uint8[H', W'] (254 / 205 / 0; ``furnished`` None
    without furniture), ``gt`` int32[H', W'] the rotated ground truth (None without one),
    ``angle_deg`` the rotation applied (counter-clockwise in the image). H', W' >= H, W (rotation
    grows the grid so that no cell is lost)."""

    plain: np.ndarray
    furnished: np.ndarray | None
    gt: np.ndarray | None
    angle_deg: float


def check_level(level, seed) -> None:
    """ValueError naming the argument unless ``level`` is an int in 0..MAX_LEVEL and ``seed`` >= 0."""
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= MAX_LEVEL:
        raise ValueError(f"robot map level must be an integer in 0..{MAX_LEVEL}, got {level!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"robot map seed must be a non-negative integer, got {seed!r}")


def _check_grid(name: str, a, shape, kind) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 2 or (shape is not None and a.shape != shape):
        want = "a 2-D array" if shape is None else f"shape {shape}"
        raise ValueError(f"robot map {name}: expected {want}, got shape {a.shape}")
    return a.astype(kind)


def degrade(free, level: int, seed: int = 0, *, furniture=None, gt=None) -> RobotMap:
    """free bool[H, W] (the plain map's free cells), furniture bool[H, W] | None (cells furniture
    covers), gt int32[H, W] | None (room labels, 0 = none) -> :class:`RobotMap` of ``level``."""
    check_level(level, seed)
    free = _check_grid("free", free, None, bool)
    if not free.any():
        raise ValueError("robot map free: the map has no free cell")
    furniture = None if furniture is None else _check_grid("furniture", furniture, free.shape, bool) & free
    gt = None if gt is None else _check_grid("gt", gt, free.shape, np.int32)
    if level == 0:
        plain = np.where(free, FREE, OCCUPIED).astype(np.uint8)
        furnished = None if furniture is None else np.where(furniture, OCCUPIED, plain).astype(np.uint8)
        return RobotMap(plain, furnished, gt, 0.0)
    p = LEVELS[level]
    rng = dict(zip(_DEFECTS, (np.random.default_rng(s) for s in
                              np.random.SeedSequence([int(seed), int(level)]).spawn(len(_DEFECTS)))))
    angle = float(rng["rotation"].uniform(-p.max_angle_deg, p.max_angle_deg))
    free = _rotate(free, angle) > 0
    furniture = None if furniture is None else (_rotate(furniture, angle) > 0) & free
    gt = None if gt is None else _rotate(gt, angle)
    clean = free.copy()
    band = ndimage.binary_dilation(free, _EIGHT, iterations=WALL_BAND) & ~free
    grid = np.where(free, FREE, np.where(band, OCCUPIED, UNKNOWN)).astype(np.uint8)
    _ragged(grid, p.ragged_share, rng["ragged"])
    _doubled(grid, p.doubled_per_100m, rng["doubled"])
    _gaps(grid, clean, p.gaps_per_100m, rng["gaps"])
    _speckle(grid, p.speckle_per_100m2, p.holes_per_100m, rng["speckle"], rng["holes"])
    _unknown_patches(grid, p.unknown_per_100m2, rng["unknown"])
    furnished = None
    if furniture is not None:
        furnished = grid.copy()
        furnished[_shadows(furniture, grid == FREE, p.shadow_m, rng["shadows"])] = UNKNOWN
        furnished[furniture] = OCCUPIED
    return RobotMap(grid, furnished, gt, angle)


def _rotate(a: np.ndarray, angle_deg: float) -> np.ndarray:
    """Nearest-neighbour rotation about the centre, the grid grown to hold every cell (0 outside)."""
    return ndimage.rotate(a.astype(np.int32), angle_deg, reshape=True, order=0, mode="constant", cval=0)


def _edge(grid: np.ndarray) -> np.ndarray:
    """bool[H, W] occupied cells touching free space (the wall edge a laser sees)."""
    return (grid == OCCUPIED) & ndimage.binary_dilation(grid == FREE, _EIGHT)


def _wall_m(grid: np.ndarray) -> float:
    return float(_edge(grid).sum()) * CELL_M


def _count(rate: float, amount: float, rng) -> int:
    """Poisson count of ``rate`` per 100 units of ``amount``, at least one (every defect of a level
    shows on every map, however small)."""
    return max(1, int(rng.poisson(rate * amount / 100.0)))


def _pick(mask: np.ndarray, n: int, rng) -> np.ndarray:
    """int[n', 2] (row, col): up to n distinct cells of ``mask`` drawn uniformly."""
    cells = np.argwhere(mask)
    if n <= 0 or len(cells) == 0:
        return cells[:0]
    return cells[rng.choice(len(cells), size=min(n, len(cells)), replace=False)]


def _ragged(grid: np.ndarray, share: float, rng) -> None:
    """One-cell wall bumps into the free space where a smooth field (stretches of ~0.3 m) is high."""
    field = ndimage.gaussian_filter(rng.standard_normal(grid.shape), sigma=3.0)
    bump = (grid == FREE) & ndimage.binary_dilation(grid == OCCUPIED, _EIGHT)
    cut = np.quantile(field[bump], 1.0 - share) if bump.any() else np.inf
    grid[bump & (field >= cut)] = OCCUPIED


def _window(shape, r: int, c: int, half: int) -> tuple[slice, slice]:
    return slice(max(r - half, 0), min(r + half + 1, shape[0])), slice(max(c - half, 0), min(c + half + 1, shape[1]))


def _doubled(grid: np.ndarray, per_100m: float, rng) -> None:
    """Windows of 1-3 m where the wall edge appears a second time, shifted 2-3 cells."""
    for r, c in _pick(_edge(grid), _count(per_100m, _wall_m(grid), rng), rng):
        win = _window(grid.shape, r, c, int(rng.integers(10, 31)))
        shift = int(rng.integers(2, 4))
        sub, edge = grid[win], _edge(grid)[win]
        copies = [ndimage.shift(edge, shift * np.array(step), order=0, cval=False) & (sub == FREE)
                  for step in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        sub[max(copies, key=np.count_nonzero)] = OCCUPIED     # the copy across the wall, into the room


def _gaps(grid: np.ndarray, clean: np.ndarray, per_100m: float, rng) -> None:
    """Gaps of 0.2-1.5 m in the wall band: glass (free) or never seen (unknown). Glass in an outer
    wall lets laser rays through: a fan of free rays 1-4 m long into the unknown beyond."""
    H, W = grid.shape
    n = _count(per_100m / 2, _wall_m(grid), rng), _count(per_100m / 2, _wall_m(grid), rng)
    for k, (r, c) in enumerate(_pick(_edge(grid), sum(n), rng)):
        glass = k < n[0]                     # half glass, half unseen
        radius = rng.uniform(0.1, 0.75) / CELL_M
        win = _window(grid.shape, r, c, int(np.ceil(radius)))
        rr, cc = np.ogrid[win[0], win[1]]
        sub = grid[win]
        disk = ((rr - r) ** 2 + (cc - c) ** 2 <= radius ** 2) & (sub == OCCUPIED)
        sub[disk] = FREE if glass else UNKNOWN
        outside = ndimage.binary_dilation(disk, _EIGHT) & (sub == UNKNOWN)
        if not (glass and outside.any()):
            continue
        inner = np.argwhere(clean[win])     # the fan points away from the room it was seen from
        away = np.array([r, c], float) - (inner.mean(0) + [win[0].start, win[1].start])
        base = np.arctan2(away[0], away[1])
        for theta in base + rng.uniform(-0.6, 0.6, size=int(rng.integers(3, 9))):
            steps = np.arange(int(rng.uniform(1.0, 4.0) / CELL_M))
            ray_r = np.round(r + steps * np.sin(theta)).astype(int)
            ray_c = np.round(c + steps * np.cos(theta)).astype(int)
            inside = (ray_r >= 0) & (ray_r < H) & (ray_c >= 0) & (ray_c < W)
            ray_r, ray_c = ray_r[inside], ray_c[inside]
            stop = np.flatnonzero(clean[ray_r, ray_c] & (steps[inside] > radius))  # ends at the next room
            end = stop[0] if len(stop) else len(ray_r)
            seg = grid[ray_r[:end], ray_c[:end]]
            grid[ray_r[:end], ray_c[:end]] = np.where(seg == UNKNOWN, FREE, seg)


def _blobs(grid: np.ndarray, cells: np.ndarray, max_cells: int, value: int, where: np.ndarray, rng) -> None:
    """Each cell of ``cells`` grows to a random 1..max_cells cluster inside its 2 x 2 neighbourhood."""
    H, W = grid.shape
    offsets = np.array([(0, 0), (0, 1), (1, 0), (1, 1)])
    for r, c in cells:
        k = int(rng.integers(1, max_cells + 1))
        for dr, dc in offsets[rng.permutation(4)[:k]]:
            rr, cc = min(r + dr, H - 1), min(c + dc, W - 1)
            if where[rr, cc]:
                grid[rr, cc] = value


def _speckle(grid: np.ndarray, per_100m2: float, holes_per_100m: float, rng_speckle, rng_holes) -> None:
    """False obstacles (1-4 cells) in free space; holes (1-3 cells) in the wall edge."""
    free = grid == FREE
    n = _count(per_100m2, free.sum() * CELL_M ** 2, rng_speckle)
    _blobs(grid, _pick(free, n, rng_speckle), 4, OCCUPIED, free, rng_speckle)
    edge = _edge(grid)
    _blobs(grid, _pick(edge, _count(holes_per_100m, _wall_m(grid), rng_holes), rng_holes), 3, FREE, edge, rng_holes)


def _unknown_patches(grid: np.ndarray, per_100m2: float, rng) -> None:
    """Disks of 0.2-0.8 m radius whose free cells the laser never saw."""
    free = grid == FREE
    for r, c in _pick(free, _count(per_100m2, free.sum() * CELL_M ** 2, rng), rng):
        radius = rng.uniform(0.2, 0.8) / CELL_M
        win = _window(grid.shape, r, c, int(np.ceil(radius)))
        rr, cc = np.ogrid[win[0], win[1]]
        sub = grid[win]
        sub[((rr - r) ** 2 + (cc - c) ** 2 <= radius ** 2) & (sub == FREE)] = UNKNOWN


def _shadows(furniture: np.ndarray, free: np.ndarray, depth_m: float, rng) -> np.ndarray:
    """bool[H, W] free cells hidden behind a furniture piece, seen from one random side per piece."""
    blobs, n = ndimage.label(furniture, _EIGHT)
    out = np.zeros(furniture.shape, bool)
    depth = max(1, int(round(depth_m / CELL_M)))
    for i, sl in enumerate(ndimage.find_objects(blobs), start=1):
        theta = rng.uniform(0, 2 * np.pi)
        win = (slice(max(sl[0].start - depth, 0), sl[0].stop + depth), slice(max(sl[1].start - depth, 0), sl[1].stop + depth))
        piece = blobs[win] == i
        hidden = np.zeros_like(piece)
        for k in range(1, depth + 1):
            hidden |= ndimage.shift(piece, (k * np.sin(theta), k * np.cos(theta)), order=0, cval=False)
        out[win] |= hidden & ~piece
    return out & free
