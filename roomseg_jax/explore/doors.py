"""Door extraction after a 360-degree scan (paper Sec. III-A): candidates -> door pairs -> waypoints.

Host side, NumPy, one episode per call; the device work (ray-gap candidates and the Eq. 2 projection
of the detector's boxes, for all agents that finished a scan) is batched in
``roomseg_jax.explore.door_evidence`` and arrives here as arrays.

A door is two jamb end points ``p, q`` (cells, ``(row, col)``) on the wall-only map, a waypoint on
each side, its width and a score. Three candidate sources share one pairing / filter / waypoint path:

* ``"rays"``: stage 1 only, ray-gap candidates (``kernels.door_candidates``);
* ``"vision"``: stage 2 only, the cells where the accepted open-door boxes' jamb strips project;
* ``"fused"``: the paper's joint set: ray candidates with projected door points within
  ``match_radius_cells`` (the original's rule), plus the projected door blobs themselves, so a door
  whose opening made no ray gap (seen obliquely, room beyond unmapped) is still found. Every
  candidate of every mode must then pair across a door-wide gap in a mapped wall line. In the
  fused mode no door comes from a ray gap alone: vision proposes or confirms, geometry pairs.

Rules after the authors' code (``shared/notes/original_implementation.md``) with its defects fixed:
the accepted width range is a parameter (default 0.6-1.3 m instead of (0.5, 1.0]); a candidate is
paired only across a clear opening that continues its own wall line (or ends at a crossing wall:
a door beside a corner), measured at the opening's edges wherever along the jamb the candidate
snapped; every filter skips a rejected door and goes on (never stops at the first one).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from roomseg_jax.config import DoorParams
from roomseg_jax.explore.types import Door
from roomseg_jax.morphology import cells as grid_cells
from roomseg_jax.sim.scene import CELL_M


# ----------------------------------------------------------------------------------- grid helpers
def segment_cells(a: np.ndarray, b: np.ndarray, trim: float = 0.0) -> np.ndarray:
    """int[k, 2] cells visited by the segment a->b (half-cell steps), leaving out ``trim`` cells at both ends."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.hypot(*(b - a)))
    if length <= 2 * trim:
        return np.zeros((0, 2), np.int64)
    t = np.linspace(trim / length, 1 - trim / length, max(int(2 * length) + 2, 2))
    pts = a[None] + t[:, None] * (b - a)[None]
    return np.unique(np.floor(pts).astype(np.int64), axis=0)


def _any_on(grid: np.ndarray, cells: np.ndarray) -> bool:
    """True when any in-map cell of ``cells`` is set in ``grid``."""
    if len(cells) == 0:
        return False
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < grid.shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < grid.shape[1])
    c = cells[ok]
    return bool(grid[c[:, 0], c[:, 1]].any())


def _cell(pt: np.ndarray, shape) -> tuple[int, int] | None:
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


def _wall_cells_near(wall: np.ndarray, cands: np.ndarray, params: "DoorParams") -> np.ndarray:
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
def _crosses(a0, a1, b0, b1) -> bool:
    """Proper intersection of segments a0-a1 and b0-b1 (2-D)."""
    def orient(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))
    return (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) and (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)


def _duplicate(a: Door, b: Door, obstacle: np.ndarray, params: DoorParams) -> bool:
    gap = float(np.hypot(*(a.mid - b.mid)))
    if gap < params.dedup_cells:
        return True
    da, db = a.q - a.p, b.q - b.p
    parallel = abs(da @ db) >= 0.95 * np.hypot(*da) * np.hypot(*db)
    return bool(parallel and gap < params.parallel_dedup_cells
                and not _any_on(obstacle, segment_cells(a.mid, b.mid, trim=1.0)))


def _visible(robot: np.ndarray, door_mid: np.ndarray, obstacle: np.ndarray) -> bool:
    """The robot sees the door's mid point: no obstacle on the line (2 cells before the mid are spared)."""
    line = door_mid - robot
    n = float(np.hypot(*line))
    if n <= 3.0:
        return True
    end = robot + line * (n - 2.0) / n
    return not _any_on(obstacle, segment_cells(robot, end, trim=0.0))


def _near_door(pt: np.ndarray, doors: list[Door], radius: float) -> bool:
    for d in doors:
        v = d.q - d.p
        t = np.clip(((pt - d.p) @ v) / max(v @ v, 1e-9), 0.0, 1.0)
        if np.hypot(*(pt - (d.p + t * v))) < radius:
            return True
    return False


def place_waypoints(p: np.ndarray, q: np.ndarray, free: np.ndarray, obstacle: np.ndarray,
                    others: list[Door], params: DoorParams) -> np.ndarray | None:
    """float32[2,2] waypoints at mid +- factor x |pq| x normal, shrunk by ``waypoint_shrink`` until each
    lies on a free, explored cell away from other doors; None if a side has none or the straight
    path between the two crosses an obstacle."""
    mid, v = 0.5 * (p + q), q - p
    length = float(np.hypot(*v))
    normal = np.array([-v[1], v[0]]) / max(length, 1e-9)
    out = []
    for side in (1.0, -1.0):
        found = None
        for k in range(params.waypoint_tries):
            w = mid + side * normal * params.waypoint_factor * length * params.waypoint_shrink ** k
            c = _cell(w, free.shape)
            if c is not None and free[c] and not _near_door(w, others, 2.0):
                found = w
                break
        if found is None:
            return None
        out.append(found)
    wps = np.asarray(out, np.float32)
    if _any_on(obstacle, segment_cells(wps[0], wps[1])):
        return None
    return wps


# ----------------------------------------------------------------------------------- the pipeline
def _support(score: np.ndarray, margin: int) -> tuple[slice, slice] | None:
    """The bounding box of ``score > 0`` grown by ``margin`` cells (inside the grid), or None when
    no cell scores: a scan's projected door cells lie within the sensor's range of the robot, so the
    per-scan work below runs on that box, not on a building's whole map."""
    rows, cols = np.flatnonzero((score > 0).any(1)), np.flatnonzero((score > 0).any(0))
    if len(rows) == 0:
        return None
    h, w = score.shape
    return (slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)),
            slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)))


def vision_candidates(vision_score: np.ndarray, params: DoorParams) -> tuple[np.ndarray, np.ndarray]:
    """Projected door cells -> one candidate per connected blob (its centroid) and the blob's best score.

    vision_score float32[H,W]: per cell, the best detector score of the boxes whose jamb strips
    project there (0 where none). Returns (points float32[k,2] cell centres, scores float32[k]).
    """
    box = _support(vision_score, 1)
    if box is None:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    score = vision_score[box]
    mask = score > 0
    lab, n = ndimage.label(mask, structure=np.ones((3, 3)))   # blobs in the same order as on the whole map
    idx = np.arange(1, n + 1)
    # centroids as ndimage.center_of_mass gives them on the whole map (global coordinates, same sums)
    count = ndimage.sum_labels(mask, lab, idx)
    grid = np.ogrid[box[0].start:box[0].stop, box[1].start:box[1].stop]
    cents = np.stack([ndimage.sum_labels(mask * g.astype(float), lab, idx) / count for g in grid], -1)
    cents = np.asarray(cents, np.float32).reshape(-1, 2) + 0.5
    scores = np.asarray(ndimage.maximum(score, lab, idx), np.float32)
    return cents, scores


def fused_candidates(ray_points: np.ndarray, vision_score: np.ndarray, params: DoorParams
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Ray candidates confirmed by projected door points within ``match_radius_cells`` (paper: joint set)."""
    r = params.match_radius_cells
    box = _support(vision_score, r)
    pts, scores = [], []
    if box is not None:
        near = ndimage.maximum_filter(vision_score[box], size=2 * r + 1, mode="constant")
        for pt in ray_points:
            c = _cell(pt, vision_score.shape)
            if c is None:
                continue
            i, j = c[0] - box[0].start, c[1] - box[1].start
            if 0 <= i < near.shape[0] and 0 <= j < near.shape[1] and near[i, j] > 0:
                pts.append(pt)
                scores.append(near[i, j])
    return np.asarray(pts, np.float32).reshape(-1, 2), np.asarray(scores, np.float32)


def extract_doors(*, wall: np.ndarray, obstacle: np.ndarray, free: np.ndarray, robot_rc: np.ndarray,
                  ray_points: np.ndarray, ray_valid: np.ndarray, vision_score: np.ndarray,
                  mode: str = "fused", known: tuple[Door, ...] = (),
                  params: DoorParams = DoorParams(), reasons: dict | None = None) -> list[Door]:
    """Doors of one finished scan of one episode.

    wall bool[H,W]: wall-only map (EnvState.wall_map, 25-150 cm points of the frames' top 3/5);
    obstacle bool[H,W]: the full obstacle map; free bool[H,W]: explored and free cells;
    robot_rc float[2] (row, col) cells; ray_points float32[R,2] / ray_valid bool[R]: stage 1
    candidates; vision_score float32[H,W]: stage 2 (see ``vision_candidates``); mode "rays" |
    "vision" | "fused"; known: doors accepted in earlier scans (new duplicates of them are dropped,
    and they count for the far-side and waypoint rules). ``reasons``, if given, counts why
    candidates were dropped. Returns the new doors, nearest first.
    """
    def drop(why: str) -> None:
        if reasons is not None:
            reasons[why] = reasons.get(why, 0) + 1

    _check_shapes(wall=wall, obstacle=obstacle, free=free, vision_score=vision_score)
    ray_points = np.asarray(ray_points, np.float32)[np.asarray(ray_valid, bool)]
    if mode == "rays":
        cands, scores = ray_points, np.ones(len(ray_points), np.float32)
    elif mode == "vision":
        cands, scores = vision_candidates(vision_score, params)
    elif mode == "fused":
        c1, s1 = fused_candidates(ray_points, vision_score, params)
        c2, s2 = vision_candidates(vision_score, params)
        cands, scores = np.concatenate([c1, c2]), np.concatenate([s1, s2])
    else:
        raise ValueError(f"extract_doors: mode must be 'rays', 'vision' or 'fused', got {mode!r}")
    robot = np.asarray(robot_rc, np.float64)
    wall_rc = _wall_cells_near(wall, cands, params)
    blocked = wall | obstacle
    pairs = []
    for pt, s, pq in zip(cands, scores, pair_candidates(cands, wall, wall_rc, obstacle, params, blocked)):
        if pq is None:
            drop("no pair")
        else:
            p, q = pq
            pairs.append((float(np.hypot(*(0.5 * (p + q) - robot))), -float(s), p, q, float(s)))
    pairs.sort(key=lambda t: (t[0], t[1]))  # nearest first, then best score
    accepted: list[Door] = []
    for _, _, p, q, s in pairs:
        door = Door(p, q, np.zeros((2, 2), np.float32), float(np.hypot(*(q - p)) * CELL_M), s, mode)
        everyone = list(known) + accepted
        if any(_duplicate(door, d, obstacle, params) for d in everyone):
            drop("duplicate")
            continue
        if not _visible(robot, door.mid, obstacle):
            drop("not visible")
            continue
        if any(_crosses(robot, door.mid, d.p, d.q) for d in everyone):
            drop("beyond another door")  # seen through another door: it belongs to a room beyond
            continue
        wps = place_waypoints(p, q, free, obstacle, everyone, params)
        if wps is None:
            drop("no waypoints")
            continue
        accepted.append(dataclasses.replace(door, waypoints=wps))
    return accepted


def _check_shapes(**grids) -> None:
    shapes = {k: np.shape(v) for k, v in grids.items()}
    if len(set(shapes.values())) != 1 or len(next(iter(shapes.values()))) != 2:
        raise ValueError(f"extract_doors: grids must share one [H, W] shape, got {shapes}")
