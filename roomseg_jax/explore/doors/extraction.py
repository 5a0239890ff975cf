"""Door extraction after a 360-degree scan (paper Sec. III-A): candidates -> door pairs -> waypoints.

Host side, NumPy, one episode per call; the device work (ray-gap candidates and the Eq. 2 projection
of the detector's boxes, for all agents that finished a scan) is batched in
``roomseg_jax.explore.doors.evidence`` and arrives here as arrays.

A door is two jamb end points ``p, q`` (cells, ``(row, col)``) on the wall-only map, a waypoint on
each side, its width and a score. Three candidate sources share one pairing (``pairing``) / filter /
waypoint path:

* ``"rays"``: stage 1 only, ray-gap candidates (``kernels.door_candidates``);
* ``"vision"``: stage 2 only, the cells where the accepted open-door boxes' jamb strips project;
* ``"fused"``: the paper's joint set: ray candidates with projected door points within
  ``match_radius_cells`` (the original's rule), plus the projected door blobs themselves, so a door
  whose opening made no ray gap (seen obliquely, room beyond unmapped) is still found. Every
  candidate of every mode must then pair across a door-wide gap in a mapped wall line. In the
  fused mode no door comes from a ray gap alone: vision proposes or confirms, geometry pairs.

Rules after the authors' released code (paper Sec. III-A; docs/DECISIONS.md 4.1-4.4) with its defects fixed:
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
from roomseg_jax.explore.doors.pairing import any_on, cell_of, pair_candidates, segment_cells, wall_cells_near
from roomseg_jax.explore.types import Door
from roomseg_jax.sim.scene import CELL_M


# ----------------------------------------------------------------------------------- grid helpers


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
                and not any_on(obstacle, segment_cells(a.mid, b.mid, trim=1.0)))


def _visible(robot: np.ndarray, door_mid: np.ndarray, obstacle: np.ndarray) -> bool:
    """The robot sees the door's mid point: no obstacle on the line (2 cells before the mid are spared)."""
    line = door_mid - robot
    n = float(np.hypot(*line))
    if n <= 3.0:
        return True
    end = robot + line * (n - 2.0) / n
    return not any_on(obstacle, segment_cells(robot, end, trim=0.0))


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
            c = cell_of(w, free.shape)
            if c is not None and free[c] and not _near_door(w, others, 2.0):
                found = w
                break
        if found is None:
            return None
        out.append(found)
    wps = np.asarray(out, np.float32)
    if any_on(obstacle, segment_cells(wps[0], wps[1])):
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
            c = cell_of(pt, vision_score.shape)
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
    wall_rc = wall_cells_near(wall, cands, params)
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
