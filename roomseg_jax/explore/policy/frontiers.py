"""Within-room exploration (paper Sec. III-B): the room's region, its frontiers and the next frontier goal.

Device part (batched over the episodes that just finished a scan, one call each):
:func:`room_regions` runs the bounded wavefront (``roomseg_jax.kernels.bounded_wavefront``) from each
robot on its own map with every known door drawn as a 3-cell virtual wall: the cells it reaches are
the room's Map Close List (MCL), the unknown cells bordering them its frontier;
:func:`robot_distances` gives the geodesic distance (cells) from each robot through region + frontier.

Host part (per episode, NumPy + scikit-learn): :func:`cluster_frontiers` groups frontier cells with
DBSCAN (eps 10 cells, min_samples 15), :func:`best_frontier` scores each cluster with
``cost = w_dist * geodesic distance - w_size * cluster size`` (cells; 1.0 and 2.0 as the authors) on
its reachable cell nearest to the centroid. :func:`frontier_goal` adds one fallback to the paper's
rule: when no reachable cluster is left, the frontier cells DBSCAN called noise are grouped
(:func:`leftover_groups`) and groups of ``min_group_cells`` or more are ranked by the same cost; the
room is finished only when neither is left (see :func:`frontier_goal` for why).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from roomseg_jax.config import FrontierParams
from roomseg_jax.morphology import box, cells as grid_cells, dilate_square, min_filter3, window_ladder
from scipy import ndimage
from sklearn.cluster import DBSCAN


@dataclasses.dataclass(frozen=True)
class Cluster:
    cells: np.ndarray    # int[n, 2] (row, col) frontier cells
    centroid: np.ndarray  # float[2] (row, col)

    @property
    def size(self) -> int:
        return int(len(self.cells))


def wavefront_inputs(free: np.ndarray, obstacle: np.ndarray, explored: np.ndarray,
                     door_walls: np.ndarray, inflate_cells: int = 1):
    """Host inputs of the bounded wavefront for one map (all bool[H, W]) -> (free, blocked, unknown).

    Obstacles are dilated by ``inflate_cells`` first (the authors' 3x3), and door walls block.
    """
    if inflate_cells > 0:
        obstacle = dilate_square(obstacle, inflate_cells)
    blocked = obstacle | door_walls
    return free & ~blocked, blocked, ~explored & ~blocked


def _default_wavefront() -> Callable:
    from roomseg_jax.kernels import bounded_wavefront
    return bounded_wavefront


_JITTED: dict = {}


def room_regions(free: np.ndarray, blocked: np.ndarray, unknown: np.ndarray, seeds: np.ndarray,
                 wavefront: Callable | None = None, window: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Batched bounded wavefront: bool[B, H, W] x 3, seeds int32[B, 2] -> (region, frontier) bool[B, H, W].

    One device call for the whole batch (``jax.vmap`` of the kernel, compiled once per shape). The
    maps are cut to the smallest window (each side a ``morphology.window_ladder`` length or the map's,
    ``_windows``) that holds each map's wave cells (free and not blocked, and the seed) one cell
    inside: the same region and frontier bit for bit (the wave moves only through those cells, and
    the frontier lies within one cell of it), at the cost of the window instead of the whole map. ``window``: the first size (default ``DISTANCE_WINDOW_CELLS``;
    0: always the whole map)."""
    import jax
    fn = wavefront or _default_wavefront()
    key = ("wave", fn)
    if key not in _JITTED:
        _JITTED[key] = jax.jit(jax.vmap(fn))
    seeds = np.asarray(seeds, np.int32)
    b, h, w = free.shape
    wave = free & ~blocked
    wave[np.arange(b), seeds[:, 0], seeds[:, 1]] = True
    found = _windows(wave, DISTANCE_WINDOW_CELLS if window is None else window, margin=1)
    if found is None:
        region, frontier = _JITTED[key](free, blocked, unknown, seeds)
        return np.asarray(region), np.asarray(frontier)
    size, starts = found
    cut = _cutter(starts, size)
    region, frontier = _JITTED[key](cut(free), cut(blocked), cut(unknown), (seeds - starts).astype(np.int32))
    return _paste(np.asarray(region), starts, (h, w)), _paste(np.asarray(frontier), starts, (h, w))


DISTANCE_WINDOW_CELLS = 320   # robot_distances / room_regions: each window side this long (16 m), 2 or 4
WINDOW_LEVELS = 3             # times as long, or the map's: the smallest that holds every map's cells (0: whole map)


def distance_windows(traversable: np.ndarray, size: tuple[int, int], margin: int = 0) -> np.ndarray | None:
    """int[B, 2] top-left corners of windows of ``size`` that hold every traversable cell of each
    map (bool[B, H, W]) ``margin`` cells inside (or at the map's edge), or None when some map's cells
    span more than that."""
    return _starts(_boxes(traversable, margin), size, traversable.shape[1:])


def _boxes(mask: np.ndarray, margin: int) -> list:
    """Each map's ``morphology.box`` of its cells grown by ``margin`` (None for a map without any)."""
    return [box(m, margin) if m.any() else None for m in mask]


def _starts(boxes: list, size: tuple[int, int], shape: tuple[int, int]) -> np.ndarray | None:
    """int[B, 2] corners of windows of ``size`` centred on each of ``boxes`` inside a map of ``shape``,
    or None when a box is bigger than the window."""
    starts = np.zeros((len(boxes), 2), np.int64)
    for i, bx in enumerate(boxes):
        if bx is None:
            continue
        for axis, (lo, hi), n in zip((0, 1), bx, shape):
            if hi - lo > size[axis]:
                return None
            # centred on the cells, inside the map
            starts[i, axis] = min(max((lo + hi - size[axis]) // 2, 0), n - size[axis])
    return starts


def _windows(mask: np.ndarray, window: int, margin: int = 0):
    """(size, starts) of the smallest window holding each map's cells, or None (the whole map): each
    side the smallest of the ``morphology.window_ladder`` lengths or the map's own that holds every
    map's cells along it (a corridor 150 cells high and 1,500 long is cut to 320 rows of the whole
    width, not planned on the whole map)."""
    _, h, w = mask.shape
    ladder = window_ladder(window, h, w, WINDOW_LEVELS)
    if not ladder:
        return None
    boxes = _boxes(mask, margin)
    need = [max([hi - lo for lo, hi in (bx[axis] for bx in boxes if bx is not None)], default=0) for axis in (0, 1)]
    size = tuple(next((n for n in [s[axis] for s in ladder] + [full] if n >= need[axis]), full)
                 for axis, full in enumerate((h, w)))
    return None if size == (h, w) else (size, _starts(boxes, size, (h, w)))


def _cutter(starts: np.ndarray, size: tuple[int, int]) -> Callable:
    """a -> a[i, window i] stacked over the maps of a bool / float [B, H, W] batch."""
    return lambda a: np.stack([a[i, r:r + size[0], c:c + size[1]] for i, (r, c) in enumerate(starts)])


def _paste(parts: np.ndarray, starts: np.ndarray, shape: tuple[int, int], fill=False) -> np.ndarray:
    """[B, h, w] windows back into [B, H, W] maps (``fill`` elsewhere)."""
    out = np.full((len(parts),) + tuple(shape), fill, parts.dtype)
    for i, (r, c) in enumerate(starts):
        out[i, r:r + parts.shape[1], c:c + parts.shape[2]] = parts[i]
    return out


def robot_distances(traversable: np.ndarray, seeds: np.ndarray, distance: Callable | None = None,
                    window: int = DISTANCE_WINDOW_CELLS) -> np.ndarray:
    """Geodesic distance (cells) from each robot cell: traversable bool[B, H, W], seeds int[B, 2] -> float32[B, H, W].

    When every map's traversable cells (the room's region and frontier, a few metres across) fit in
    a window whose sides are ``morphology.window_ladder`` lengths (``window`` x 1, 2, 4) or the map's
    own (not both), the field is solved on the smallest such window (``_windows``) and ``inf``
    written elsewhere: the same values bit for bit (cells outside are blocked either way, and the
    solver treats the grid's edge as it treats a blocked cell), at a fraction of a big map's cost."""
    import jax
    if distance is None:
        from roomseg_jax.kernels import geodesic_distance as distance
    key = ("dist", distance)
    if key not in _JITTED:
        _JITTED[key] = jax.jit(jax.vmap(distance))
    b, h, w = traversable.shape
    sources = np.zeros((b, h, w), bool)
    sources[np.arange(b), seeds[:, 0], seeds[:, 1]] = True
    trav = traversable | sources
    found = _windows(trav, window)
    if found is None:
        return np.asarray(_JITTED[key](trav, sources))
    size, starts = found
    cut = _cutter(starts, size)
    return _paste(np.asarray(_JITTED[key](cut(trav), cut(sources))), starts, (h, w), np.inf)


def warm_up(nb: int, shape: tuple[int, int], wavefront: Callable | None = None,
            distance: Callable | None = None) -> None:
    """Compiles :func:`room_regions` and :func:`robot_distances` for ``nb`` maps of ``shape`` at every
    window size of ``morphology.window_ladder`` and on the whole map (``BatchRunner.precompile``)."""
    h, w = shape
    for size in window_ladder(DISTANCE_WINDOW_CELLS, h, w, WINDOW_LEVELS) + [(h, w)]:
        one = np.zeros((nb,) + tuple(size), bool)
        one[:, 0, 0] = True
        seeds = np.zeros((nb, 2), np.int32)
        region, frontier = room_regions(one, ~one, ~one, seeds, wavefront, window=0)
        robot_distances(region | frontier, seeds, distance, window=0)


def cluster_frontiers(frontier: np.ndarray, params: FrontierParams = FrontierParams(),
                      ignore: np.ndarray | None = None) -> list[Cluster]:
    """DBSCAN over the frontier cells of one map (bool[H, W]); noise points are dropped.

    ``ignore`` bool[H, W]: cells not to consider (the blacklist of goals already tried).
    Clusters come sorted by their first cell, so the result is deterministic.
    """
    if ignore is not None:
        frontier = frontier & ~ignore
    cells = grid_cells(frontier)
    if len(cells) < params.min_samples:
        return []
    labels = DBSCAN(eps=params.eps_cells, min_samples=params.min_samples).fit_predict(cells.astype(np.float64))
    out = []
    for k in range(labels.max() + 1):
        pts = cells[labels == k]
        out.append(Cluster(cells=pts, centroid=pts.mean(0)))
    return out


def best_frontier(clusters: list[Cluster], dist: np.ndarray,
                  params: FrontierParams = FrontierParams()) -> tuple[np.ndarray, float] | None:
    """The lowest-cost cluster's goal cell (row, col float[2], cell centre) and its cost, or None.

    The goal of a cluster is its reachable cell (finite ``dist`` float[H, W]) nearest to its centroid;
    clusters with no reachable cell are skipped. Ties go to the earlier cluster.
    """
    best = None
    for cl in clusters:
        d = dist[cl.cells[:, 0], cl.cells[:, 1]]
        ok = np.isfinite(d)
        if not ok.any():
            continue
        cells, d = cl.cells[ok], d[ok]
        i = int(np.argmin(((cells - cl.centroid) ** 2).sum(1)))
        cost = params.w_dist * float(d[i]) - params.w_size * cl.size
        if best is None or cost < best[1]:
            best = (cells[i].astype(np.float64) + 0.5, cost)
    return best


def leftover_groups(frontier: np.ndarray, clusters: list[Cluster], params: FrontierParams = FrontierParams(),
                    ignore: np.ndarray | None = None) -> list[Cluster]:
    """The frontier cells of ``frontier`` bool[H, W] outside every cluster (DBSCAN noise, blacklist
    ``ignore`` removed), grouped by single linkage at ``eps_cells`` (cells chained at most eps apart);
    groups smaller than ``min_group_cells`` are dropped. Sorted by their first cell (deterministic)."""
    rest = frontier.copy() if ignore is None else frontier & ~ignore
    for cl in clusters:
        rest[cl.cells[:, 0], cl.cells[:, 1]] = False
    cells = grid_cells(rest)
    if len(cells) < params.min_group_cells:
        return []
    labels = DBSCAN(eps=params.eps_cells, min_samples=1).fit_predict(cells.astype(np.float64))
    groups = [cells[labels == k] for k in range(labels.max() + 1)]
    return [Cluster(cells=g, centroid=g.mean(0)) for g in groups if len(g) >= params.min_group_cells]


def frontier_goal(frontier: np.ndarray, dist: np.ndarray, params: FrontierParams = FrontierParams(),
                  ignore: np.ndarray | None = None) -> np.ndarray | None:
    """The next frontier goal (row, col float[2]) of a frontier mask bool[H, W], or None when done.

    First the paper's rule: the best reachable DBSCAN cluster (:func:`best_frontier`). If none is
    left, the leftover groups (:func:`leftover_groups`) ranked by the same cost. Why: with the
    paper's eps = 10 cells and min_samples = 15, a frontier shorter than ~15 cells (a doorway seen
    edge-on, a corridor end glimpsed past furniture, the strip of unknown floor left at the edge of
    one scan) forms no cluster at all, and the paper's rule would close the room while reachable
    unknown space remains.
    Falling back only when no cluster is left keeps the paper's choice whenever it has one; the
    blacklist (goals reached or missed are not chosen again) still bounds the extra visits. Groups
    under ``min_group_cells`` (10 cells, 0.5 m of frontier) are left out: smaller groups cost many
    steps for little coverage, a larger limit loses coverage (measurements: docs/DECISIONS.md 5.1-5.2).
    """
    clusters = cluster_frontiers(frontier, params, ignore=ignore)
    best = best_frontier(clusters, dist, params)
    if best is None:
        best = best_frontier(leftover_groups(frontier, clusters, params, ignore), dist, params)
    return None if best is None else best[0]


def open_rim(region: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """bool[H, W]: the cells 8-adjacent to ``region`` that are neither in it nor ``blocked``.

    That is the region's frontier (never-observed cells) plus the cells observed but never seen free:
    floor or ceiling points beyond a column's nearest obstacle, where the carving stopped
    (``kernels.projection``), e.g. the floor glimpsed past a table. The wavefront cannot enter them
    and they are no frontier, yet space behind them may be unseen.
    """
    return dilate_square(region, 1) & ~region & ~blocked


def rim_distances(dist: np.ndarray, region: np.ndarray, rim: np.ndarray) -> np.ndarray:
    """float[H, W]: ``dist`` (geodesic cells over region + frontier) extended one step onto ``rim``."""
    inside = np.where(region, dist, np.inf)
    step = min_filter3(inside) + 1.0
    return np.where(rim & ~np.isfinite(dist), step, dist)


def goal_distance(dist: np.ndarray, region: np.ndarray | None, rc) -> float:
    """Geodesic cells to the goal cell ``rc`` (row, col): ``dist`` there or, for a rim goal outside
    region + frontier (``rim_goal``: cells seen but never carved free, which the wavefront does not
    enter), one step beyond its nearest region cell, the rule of :func:`rim_distances`. Why: a missed
    goal is judged by the progress toward it; measured on the raw field, a rim goal is infinitely far
    however near the robot came, and was dropped with the unseen space behind it (DECISIONS 5.5).
    ``region`` None: ``dist`` alone."""
    r, c = int(rc[0]), int(rc[1])
    d = float(dist[r, c])
    if np.isfinite(d) or region is None:
        return d
    r0, c0 = max(r - 1, 0), max(c - 1, 0)
    near = np.where(np.asarray(region[r0:r + 2, c0:c + 2], bool), np.asarray(dist[r0:r + 2, c0:c + 2]), np.inf)
    return float(near.min()) + 1.0


def hiding_rim(region: np.ndarray, blocked: np.ndarray, explored: np.ndarray,
               params: FrontierParams = FrontierParams()) -> np.ndarray:
    """bool[H, W]: the cells of :func:`open_rim` whose connected unblocked space outside ``region``
    holds >= ``rim_min_unseen_cells`` cells never observed (``explored`` False): the rim that may hide
    unseen space, unlike the strip of floor glimpsed behind a sofa against a wall."""
    rim = open_rim(region, blocked)
    if not rim.any():
        return rim
    lab, n = ndimage.label(~region & ~blocked, structure=np.ones((3, 3), bool))
    unseen = np.bincount(lab[~explored], minlength=n + 1)
    unseen[0] = 0
    return rim & (unseen >= params.rim_min_unseen_cells)[lab]


def rim_goal(region: np.ndarray, blocked: np.ndarray, explored: np.ndarray, dist: np.ndarray,
             goal_of: Callable, params: FrontierParams = FrontierParams()) -> tuple[np.ndarray | None, np.ndarray]:
    """(goal or None, the distances it was ranked with): a selector's goal rule ``goal_of(mask, dist)``
    on the region's :func:`open_rim`, for when its frontier left no goal, before the room (or, for a
    frontier baseline, the episode) is given up. Why: a room whose far part the robot glimpsed only
    past furniture has no frontier there and closed early, its exit door never seen. Only rim cells
    whose connected unblocked space outside the region holds >= ``rim_min_unseen_cells`` cells never
    observed count: the strip of floor glimpsed behind a sofa against a wall hides nothing
    (measurements: docs/DECISIONS.md 5.3).
    ``blocked`` bool[H, W]: the wavefront's blocked cells (every door of the region a wall);
    ``explored`` bool[H, W]: cells observed at all (points or carving)."""
    rim = hiding_rim(region, blocked, explored, params)
    if not rim.any():
        return None, dist
    dist = rim_distances(dist, region, rim)
    return goal_of(rim, dist), dist


def blacklist_disk(mask: np.ndarray, rc: np.ndarray, radius: int) -> None:
    """Marks a disk of ``radius`` cells around ``rc`` in ``mask`` bool[H, W], in place."""
    h, w = mask.shape
    r, c = int(rc[0]), int(rc[1])
    r0, r1, c0, c1 = max(r - radius, 0), min(r + radius + 1, h), max(c - radius, 0), min(c + radius + 1, w)
    rr, cc = np.ogrid[r0:r1, c0:c1]
    mask[r0:r1, c0:c1] |= (rr - r) ** 2 + (cc - c) ** 2 <= radius * radius


def wave_seed(free_in: np.ndarray, robot_rc: np.ndarray, search: int = 8) -> np.ndarray:
    """int32[2]: the robot's cell, or the nearest wavefront-free cell within ``search`` cells when the
    robot stands on a door's virtual wall or an inflated obstacle (in a doorway, next to furniture)."""
    h, w = free_in.shape
    r, c = int(np.clip(robot_rc[0], 0, h - 1)), int(np.clip(robot_rc[1], 0, w - 1))
    if free_in[r, c]:
        return np.array([r, c], np.int32)
    r0, c0 = max(r - search, 0), max(c - search, 0)
    win = free_in[r0:r + search + 1, c0:c + search + 1]
    cand = grid_cells(win)
    if len(cand) == 0:
        return np.array([r, c], np.int32)
    i = int(np.argmin(((cand + [r0, c0] - [r, c]) ** 2).sum(1)))
    return (cand[i] + [r0, c0]).astype(np.int32)
