"""Door pairing on the wall-only map (paper Sec. III-A): a candidate point snaps to the wall line
it lies on and pairs with the jamb across one clear, door-wide opening that continues that wall
line (or ends at a crossing wall: a door beside a corner), measured at the opening's edges wherever
along the jamb the candidate snapped. Host side, NumPy, one episode per call
(``extraction.extract_doors``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from roomseg_jax.morphology import cells as grid_cells
from roomseg_jax.sim.scene import CELL_M

if TYPE_CHECKING:
    from roomseg_jax.config import DoorParams


def segment_cells(a: np.ndarray, b: np.ndarray, trim: float = 0.0) -> np.ndarray:
    """int[k, 2] cells visited by the segment a->b (half-cell steps), leaving out ``trim`` cells at both ends."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.hypot(*(b - a)))
    if length <= 2 * trim:
        return np.zeros((0, 2), np.int64)
    t = np.linspace(trim / length, 1 - trim / length, max(int(2 * length) + 2, 2))
    pts = a[None] + t[:, None] * (b - a)[None]
    return np.unique(np.floor(pts).astype(np.int64), axis=0)


def any_on(grid: np.ndarray, cells: np.ndarray) -> bool:
    """True when any in-map cell of ``cells`` is set in ``grid``."""
    if len(cells) == 0:
        return False
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < grid.shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < grid.shape[1])
    c = cells[ok]
    return bool(grid[c[:, 0], c[:, 1]].any())


def cell_of(pt: np.ndarray, shape) -> tuple[int, int] | None:
    r, c = int(np.floor(pt[0])), int(np.floor(pt[1]))
    return (r, c) if 0 <= r < shape[0] and 0 <= c < shape[1] else None


def snap_to_wall(wall_rc: np.ndarray, point: np.ndarray, radius: float) -> np.ndarray | None:
    """The centre of the wall cell nearest to ``point`` (within ``radius`` cells), or None."""
    if len(wall_rc) == 0:
        return None
    centres = wall_rc + 0.5
    d = np.hypot(*(centres - point).T)
    k = int(np.argmin(d))
    return centres[k].astype(np.float32) if d[k] <= radius else None


def _lookup(grid: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """bool[...]: grid value at the cells of float points [..., 2]; False outside the map."""
    return _lookup_all((grid,), pts)[0]


def _lookup_all(grids: tuple[np.ndarray, ...], pts: np.ndarray) -> list[np.ndarray]:
    """:func:`_lookup` of several grids of one shape at the same points (the cells found once)."""
    h, w = grids[0].shape
    r, c = np.floor(pts[..., 0]).astype(np.int64), np.floor(pts[..., 1]).astype(np.int64)
    ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    # np.where, not np.clip: the same cells where ok, a third of the cost on the small arrays here
    r, c = np.where(ok, r, 0), np.where(ok, c, 0)
    return [ok & g[r, c] for g in grids]


def _wall_behind(wall: np.ndarray, ends: np.ndarray, u: np.ndarray, params: "DoorParams"
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(jamb, line) bool[Q] each: the end point is a jamb, its wall going on behind it away from
    the opening (-u); and whether by the first rule below (its wall line continues).

    ends float[Q,2] (the jamb's last wall cell centre), u float[Q,2] unit vectors pointing into the
    opening. A wall cell within 1.5 cells of a sample point counts as wall there (within
    ``crossing_reach`` for the crossing wall, so that a chord a few degrees off it fails). Either

    * the wall line continues: wall at >= ``behind_fraction`` of the distances 2..8 cells behind; or
    * (``corner_jambs``) a door beside a crossing wall: the wall runs unbroken from the end to a
      perpendicular wall 1..6 cells behind it, and that wall covers >= ``behind_fraction`` of the
      distances 2..8 cells along the normal on both sides (a wall passing the jamb's end, not the
      jamb's own wall seen end-on: an opening that leaves a wall's end at right angles is no door).

    Works on hollow walls (only the two faces seen); rejects a corner of a room as a jamb (the
    opening of a corner chord runs diagonally, no wall crosses behind its ends) and lone blobs.
    """
    n = np.stack([-u[:, 1], u[:, 0]], -1)

    def wall_at(points, across, reach):
        """points [Q, ..., 2] -> bool[Q, ...]: a wall cell within ``reach`` cells along ``across``."""
        lateral = np.arange(-reach, reach + 0.01, 0.5)
        pts = points[..., None, :] + lateral[:, None] * across.reshape((-1,) + (1,) * (points.ndim - 1) + (2,))
        return _lookup(wall, pts).any(-1)

    k = np.arange(1.0, 9.0)
    behind = wall_at(ends[:, None, :] - k[None, :, None] * u[:, None, :], n, 1.5)     # [Q, 8]
    ok = behind[:, 1:].mean(-1) >= params.behind_fraction
    if not params.corner_jambs or ok.all():
        return ok, ok
    d = np.arange(1.0, 7.0)
    m = np.arange(2.0, 9.0)
    base = ends[:, None, :] - d[None, :, None] * u[:, None, :]                      # [Q, D, 2]
    sides = [wall_at(base[:, :, None, :] + sgn * m[None, None, :, None] * n[:, None, None, :], u,
                     params.crossing_reach)
             for sgn in (1.0, -1.0)]                                                 # [Q, D, M]
    crossing = np.minimum(sides[0].mean(-1), sides[1].mean(-1)) >= params.behind_fraction   # [Q, D]
    reached = np.cumprod(np.concatenate([np.ones((len(u), 1), bool), behind[:, :5]], 1), 1).astype(bool)
    return ok | (crossing & reached).any(-1), ok


def _wall_end(wall: np.ndarray, ends: np.ndarray, u: np.ndarray) -> np.ndarray:
    """bool[Q]: each jamb end is the end of its wall, not a point on the face of a wall running
    across the opening's line (a T junction): at 4..8 cells along the normal, on at least one side,
    under 70 % of the samples have wall within 1.5 cells into the opening to 3 cells behind the end."""
    n = np.stack([-u[:, 1], u[:, 0]], -1)
    m = np.arange(4.0, 9.0)
    back = np.arange(-1.5, 3.01, 0.5)   # across the wall's thickness: a slanted opening's normal leaves it
    sides = []
    for sgn in (1.0, -1.0):
        pts = (ends[:, None, None, :] + sgn * m[None, :, None, None] * n[:, None, None, :]
               - back[None, None, :, None] * u[:, None, None, :])
        sides.append(_lookup(wall, pts).any(-1).mean(-1))
    return np.minimum(*sides) < 0.7


# ---------------------------------------------------------------------------------------- pairing
_SAMPLES = 128   # samples along a candidate opening: < 0.3 cells apart at the longest one


def _edge(blocked: np.ndarray, a: np.ndarray, u: np.ndarray, s_blocked: np.ndarray, s_clear: np.ndarray,
          iters: int = 16) -> np.ndarray:
    """float[Q]: where the rays a + s u (``a`` float[2] or float[Q, 2], ``u`` float[Q, 2]) cross from a
    blocked into a clear cell, by bisection between the known blocked and clear distances (exact to
    2**-iters of a sample step)."""
    s_blocked, s_clear = s_blocked.astype(np.float64), s_clear.astype(np.float64)
    for _ in range(iters):
        mid = 0.5 * (s_blocked + s_clear)
        hit = _lookup(blocked, a + mid[:, None] * u)
        s_blocked = np.where(hit, mid, s_blocked)
        s_clear = np.where(hit, s_clear, mid)
    return 0.5 * (s_blocked + s_clear)


def _within(cells: np.ndarray, point: np.ndarray, reach: float) -> np.ndarray:
    """The cells int[N, 2] (row-major order, as ``np.argwhere`` gives them) whose centres lie within
    ``reach`` cells of ``point`` along both axes, in their order: a row band found by bisection."""
    if len(cells) == 0:
        return cells
    rows = cells[:, 0]
    i0 = np.searchsorted(rows, point[0] - reach - 1.0, "left")
    i1 = np.searchsorted(rows, point[0] + reach + 1.0, "right")
    band = cells[i0:i1]
    return band[np.abs(band[:, 1] + 0.5 - point[1]) <= reach + 1.0]


def _pair_reach(params: "DoorParams") -> float:
    """Cells from a candidate to the farthest wall cell ``pair_candidate`` can use: the snap, then the
    widest opening with a jamb run at each end, and a cell to spare."""
    return params.snap_radius + params.max_door_width_m / CELL_M + 2 * params.jamb_run_cells + 2


def wall_cells_near(wall: np.ndarray, cands: np.ndarray, params: "DoorParams") -> np.ndarray:
    """int[N, 2]: the wall cells that ``pair_candidate`` can reach from the candidates float[K, 2], in
    ``np.argwhere(wall)``'s order (row-major), found on the candidates' box instead of the whole map."""
    if len(cands) == 0:
        return np.zeros((0, 2), np.int64)
    reach = _pair_reach(params)
    lo = np.maximum(np.floor(cands.min(0) - reach - 1).astype(np.int64), 0)
    hi = np.minimum(np.ceil(cands.max(0) + reach + 2).astype(np.int64), wall.shape)
    if not (hi > lo).all():
        return np.zeros((0, 2), np.int64)
    return grid_cells(wall[lo[0]:hi[0], lo[1]:hi[1]]) + lo


def pair_candidate(point: np.ndarray, wall: np.ndarray, wall_rc: np.ndarray, obstacle: np.ndarray,
                   params: "DoorParams", blocked: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """Candidate -> (p, q), the two edges of the clear opening nearest to it in a wall line.

    ``wall_rc`` int[N, 2]: ``np.argwhere(wall)`` (row-major); ``blocked``: ``wall | obstacle`` if the
    caller has it (one per scan, not one per candidate).

    The candidate snaps to the nearest wall cell a; every wall cell b whose segment a->b reads
    *wall, one clear run, wall* (no obstacle in the run; up to ``jamb_run_cells`` of wall at each
    end, so a snap a few cells back from the jamb end still pairs) is an opening of that run's
    width. Kept: widths in ``[min_door_width_m, max_door_width_m]`` whose wall continues behind both edges
    along a->b (a doorway is a gap in a wall line; this rejects room corners and gaps between
    furniture blobs), or behind one edge a crossing wall while the other edge ends its wall
    (``_wall_behind``, ``_wall_end``); returned: the narrowest (then the shortest a->b), as the points
    where the segment leaves the wall (the jamb faces), so that |p - q| is the clear width.
    """
    return pair_candidates(np.asarray(point, np.float64)[None], wall, wall_rc, obstacle, params, blocked)[0]


_COARSE = 8   # every 8th sample first (:func:`_may_pair`)


def _may_pair(a: np.ndarray, b: np.ndarray, dist: np.ndarray, wall: np.ndarray, obstacle: np.ndarray,
              lo: float) -> np.ndarray:
    """bool[Q]: the segments a->b (float[Q, 2] each, ``dist`` float[Q] their lengths) that every 8th
    of :func:`pair_candidates`' samples does not already rule out. Exact: a segment is rejected only where the whole set of
    samples would reject it too, because the coarse samples are some of the same samples: one on an
    obstacle that is no wall (the run or a jamb would hold it), a blocked one between two clear ones
    (two runs), or none clear where the spacing is finer than the narrowest opening (a run of ``lo``
    cells holds a coarse sample). Why: most segments from a snap point run along its wall or across
    the room, and the full test of 128 samples each was most of the pairing's time."""
    t = np.linspace(0.0, 1.0, _SAMPLES)[::_COARSE][None, :]
    seg = a[:, None, :] + t[..., None] * (b - a)[:, None, :]
    on_wall, on_obstacle = _lookup_all((wall, obstacle), seg)
    clear = ~(on_wall | on_obstacle)
    first = np.argmax(clear, axis=1)
    last = clear.shape[1] - 1 - np.argmax(clear[:, ::-1], axis=1)
    idx = np.arange(clear.shape[1])[None, :]
    two_runs = ((idx > first[:, None]) & (idx < last[:, None]) & ~clear).any(1)
    none_clear = ~clear.any(1) & ((_COARSE + 2) * dist / (_SAMPLES - 1) < lo)
    return ~(on_obstacle & ~on_wall).any(1) & ~two_runs & ~none_clear


def pair_candidates(points: np.ndarray, wall: np.ndarray, wall_rc: np.ndarray, obstacle: np.ndarray,
                    params: "DoorParams", blocked: np.ndarray | None = None
                    ) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """:func:`pair_candidate` of every candidate of ``points`` float[K, 2], in one pass: the openings
    (a->b segments) of all candidates are tested together, so that the NumPy calls are made once per
    scan instead of once per candidate. Each candidate's result is the same as its own call's, bit for
    bit: every test is elementwise over the segments."""
    lo, hi = params.min_door_width_m / CELL_M, params.max_door_width_m / CELL_M
    run = params.jamb_run_cells
    if blocked is None:
        blocked = wall | obstacle
    points = np.asarray(points, np.float64).reshape(-1, 2)
    out: list = [None] * len(points)
    reach = _pair_reach(params)
    rows = []   # (owner, a, b, |b - a|) of each candidate's segments
    for i, point in enumerate(points):
        # only the wall cells the snap and the pairing can reach (the same cells in the same order)
        near = _within(wall_rc, point, reach)
        a = snap_to_wall(near, point, params.snap_radius)
        if a is None:
            continue
        b = near + 0.5
        dist = np.hypot(*(b - a).T)
        sel = (dist - 1.0 >= lo) & (dist - 1.0 <= hi + 2 * run)
        b, dist = b[sel], dist[sel]
        rows.append((np.full(len(b), i), np.broadcast_to(a.astype(np.float64), b.shape), b, dist))
    if not rows:
        return out
    owner, a, b, dist = (np.concatenate(col) for col in zip(*rows))
    keep = _may_pair(a, b, dist, wall, obstacle, lo)
    owner, a, b, dist = owner[keep], a[keep], b[keep], dist[keep]
    u = (b - a) / dist[:, None]
    t = np.linspace(0.0, 1.0, _SAMPLES)[None, :]
    seg = a[:, None, :] + t[..., None] * (b - a)[:, None, :]                  # [Q, S, 2]
    on_wall, on_obstacle = _lookup_all((wall, obstacle), seg)
    clear = ~(on_wall | on_obstacle)
    # one clear run: its first / last sample, and no blocked sample between them
    first = np.argmax(clear, axis=1)
    last = _SAMPLES - 1 - np.argmax(clear[:, ::-1], axis=1)
    idx = np.arange(_SAMPLES)[None, :]
    inside = (idx >= first[:, None]) & (idx <= last[:, None])
    ok = clear.any(1) & ~(inside & ~clear).any(1) & ~(~inside & ~on_wall).any(1)
    step = dist / (_SAMPLES - 1)
    # the sampled run is within a step of the exact one: cheap bounds first, bisection on the rest
    ok &= ((last - first + 2) * step >= lo) & ((last - first) * step <= hi)
    ok &= ((first - 1) * step <= run + 0.5) & (dist - (last + 1) * step <= run + 0.5)
    k = np.flatnonzero(ok)
    s0, s1 = np.zeros(len(b)), np.zeros(len(b))
    # both edges in one bisection (each ray on its own: the same values as two calls)
    edges = _edge(blocked, np.concatenate([a[k], a[k]]), np.concatenate([u[k], u[k]]),
                  np.concatenate([(first[k] - 1) * step[k], (last[k] + 1) * step[k]]),
                  np.concatenate([first[k] * step[k], last[k] * step[k]]))
    s0[k], s1[k] = edges[:len(k)], edges[len(k):]
    width = s1 - s0
    ok &= (width >= lo) & (width <= hi) & (s0 <= run + 0.5) & (dist - s1 <= run + 0.5)
    p_edge = a + s0[:, None] * u
    q_edge = a + s1[:, None] * u
    p_end, q_end = p_edge - 0.5 * u, q_edge + 0.5 * u      # the jambs' last wall cells
    line_p, line_q = np.zeros_like(ok), np.zeros_like(ok)
    for end, line, sgn in ((p_end, line_p, 1.0), (q_end, line_q, -1.0)):
        k = np.flatnonzero(ok)
        ok[k], line[k] = _wall_behind(wall, end[k], sgn * u[k], params)
    # a door beside a crossing wall needs its other jamb to end a wall: otherwise it is a cut across a
    # corridor from a T junction (or a jamb) to the opposite wall
    corner = ok & ~(line_p & line_q)
    if corner.any():
        k = np.flatnonzero(corner)
        ends = np.where(line_p[k, None], p_end[k], q_end[k])
        ok[k] = _wall_end(wall, ends, u[k]) & (line_p[k] | line_q[k])
    cand = np.flatnonzero(ok)
    # per candidate: the narrowest opening, then the shortest a->b
    for j in cand[np.lexsort((dist[cand], np.round(width[cand], 3), owner[cand]))]:
        i = int(owner[j])
        if out[i] is None:
            out[i] = (p_edge[j].astype(np.float32), q_edge[j].astype(np.float32))
    return out


# ---------------------------------------------------------------------------------------- filters
