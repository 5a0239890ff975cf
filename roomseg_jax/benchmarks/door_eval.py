"""Door extraction after a full scan sequence: precision / recall of doors for rays, vision, fused.

The paper's claim (Sec. III-A) in one table: ray gaps alone give false doors in clutter, vision
removes them. For every scene of the suite (unseen test seeds) a robot scans 360 degrees (12 views
of 30 degrees) at up to 4 points per ground-truth room (``scan_points``: every clear cell within
2.5 m of one), visiting them in nearest-next order; after
each scan the agent's maps (all points, and the wall-only map from the frames' top 3/5) are updated
with ``kernels.project_depth`` and doors are extracted with ``explore.doors.extract_doors`` in each
mode, earlier doors of the same mode being known. A reported door is true when both end points lie
within ``tol_m`` (0.3 m) of an open ground-truth door's end points (either order); each true door
is matched once.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from scipy import ndimage

from detector.dataset import SPLIT_SEEDS, procedural_scene, render_views
from roomseg_jax.explore.doors import extraction as dx
from roomseg_jax.explore.doors.evidence import EvidenceParams, scan_evidence
from roomseg_jax.kernels import projection as pj
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.sim.env import EnvParams
from roomseg_jax.sim.scene import CELL_M

MODES = ("rays", "vision", "fused")
WALL_ROWS = 0.6          # the wall-only map takes points from the top 3/5 of each frame
CLEARANCE = 4            # cells (0.18 m robot radius)
COVER_CELLS = 50.0       # every clear cell of a room within 2.5 m of one of its scan points


def scan_points(scene, cover_cells: float = COVER_CELLS, per_room: int = 4) -> list[np.ndarray]:
    """Scan positions, cells: per GT room its most open cell, then (greedy k-centre) the clear cell
    farthest from the chosen ones until every clear cell of the room is within ``cover_cells``
    (at most ``per_room``); all ordered nearest-next from the first room's first point."""
    from roomseg_jax.sim.scene import passable
    room = np.asarray(scene.room)
    clear = ndimage.distance_transform_edt(np.asarray(passable(scene)))
    pts = []
    for r in range(1, int(room.max()) + 1):
        cells = np.argwhere((room == r) & (clear > CLEARANCE)) + 0.5
        if len(cells) == 0:
            continue
        chosen = [cells[np.argmax(clear[tuple(np.floor(cells).astype(int).T)])]]
        gap = np.hypot(*(cells - chosen[0]).T)
        while gap.max() > cover_cells and len(chosen) < per_room:
            chosen.append(cells[np.argmax(gap)])
            gap = np.minimum(gap, np.hypot(*(cells - chosen[-1]).T))
        pts += [c.astype(np.float32) for c in chosen]
    order, left = [0], list(range(1, len(pts)))
    while left:
        last = pts[order[-1]]
        k = min(left, key=lambda i: float(np.hypot(*(pts[i] - last))))
        order.append(k)
        left.remove(k)
    return [pts[i] for i in order]


@dataclasses.dataclass
class _Maps:
    amap: pj.AgentMap
    wall: pj.AgentMap


_PROJECT = {}


def _projector(camera: CameraIntrinsics):
    """jit: (full map, wall map, depth[V,h,w], poses[V,3]) -> both maps after the V frames."""
    if camera not in _PROJECT:
        top = jnp.asarray(np.arange(camera.height)[:, None] < WALL_ROWS * camera.height) & jnp.ones(
            (1, camera.width), bool)

        def run(amap, wall, depth, poses):
            def body(carry, x):
                a, w = carry
                d, p = x
                a = pj.project_depth(a, d, p, camera)
                w = pj.project_depth(w, d, p, camera, pixel_mask=top)
                return (a, w), None
            (amap, wall), _ = jax.lax.scan(body, (amap, wall), (depth, poses))
            return amap, wall
        _PROJECT[camera] = jax.jit(run)
    return _PROJECT[camera]


def match_doors(found: list[dx.Door], gt: np.ndarray, tol_cells: float) -> tuple[int, int]:
    """(true positives, false positives): greedy, each GT door (float[D,4] r0,c0,r1,c1) matched once."""
    used = np.zeros(len(gt), bool)
    tp = 0
    for d in sorted(found, key=lambda d: -d.score):
        best, best_err = -1, np.inf
        for j, (r0, c0, r1, c1) in enumerate(gt):
            if used[j]:
                continue
            a, b = np.array([r0, c0]), np.array([r1, c1])
            err = min(max(np.hypot(*(d.p - a)), np.hypot(*(d.q - b))),
                      max(np.hypot(*(d.p - b)), np.hypot(*(d.q - a))))
            if err <= tol_cells and err < best_err:
                best, best_err = j, err
        if best >= 0:
            used[best] = True
            tp += 1
    return tp, len(found) - tp


def scene_doors(scene, det, camera=CameraIntrinsics(), params=dx.DoorParams(),
                eparams=EvidenceParams(), reasons: dict | None = None,
                sensor_range_m: float = EnvParams().sensor_range_m) -> dict[str, list[dx.Door]]:
    """Run the scan sequence on one scene; the doors each mode reports at the end.

    After every scan, doors are extracted from that scan's evidence on the maps so far. A final
    pass re-runs each scan's evidence (from its own robot position) on the final maps, with the
    doors found so far known: a candidate whose far jamb was not mapped yet at its scan gets paired
    once a later scan has mapped it (the explorer can do the same when it revisits a room).
    """
    H, W = scene.shape
    maps = _Maps(pj.init_agent_map(H, W), pj.init_agent_map(H, W))
    project = _projector(camera)
    found = {m: [] for m in MODES}
    history = []

    def extract(ev, rc, grids):
        for mode in MODES:
            found[mode] += dx.extract_doors(**grids, robot_rc=rc, ray_points=ev.ray_points,
                                            ray_valid=ev.ray_valid, vision_score=ev.vision_score, mode=mode,
                                            known=tuple(found[mode]), params=params,
                                            reasons=None if reasons is None else reasons.setdefault(mode, {}))

    for rc in scan_points(scene):
        n = EnvParams().scan_views   # the world's 360-degree scan
        heads = np.arange(n, dtype=np.float32) * np.float32(2 * np.pi / n)
        poses = np.concatenate([np.tile(rc, (n, 1)), heads[:, None]], 1).astype(np.float32)
        rgb, depth, _ = render_views(scene, poses, camera)
        maps.amap, maps.wall = project(maps.amap, maps.wall, jnp.asarray(depth), jnp.asarray(poses))
        grids = dict(free=np.asarray(pj.free_map(maps.amap)), obstacle=np.asarray(pj.obstacle_map(maps.amap)),
                     wall=np.asarray(pj.obstacle_map(maps.wall)))
        ev = scan_evidence(det, rgb[None], depth[None], poses[None], grids["free"][None], rc[None], camera,
                           sensor_range_m, params=eparams)[0]
        history.append((ev, rc))
        extract(ev, rc, grids)
    for ev, rc in history:  # the final pass on the complete maps
        extract(ev, rc, grids)
    return found


def door_table(det, seeds=None, tol_m: float = 0.3, log=print) -> dict:
    """Precision / recall of doors per mode over the suite (default: the detector's test seeds)."""
    seeds = list(SPLIT_SEEDS["test"][:12] if seeds is None else seeds)
    params = dx.DoorParams()
    tot = {m: [0, 0] for m in MODES}
    n_gt = 0
    for i, seed in enumerate(seeds):
        scene = procedural_scene(seed)
        gt = np.asarray(scene.doors)[np.asarray(scene.door_open) & np.asarray(scene.door_valid)]
        n_gt += len(gt)
        found = scene_doors(scene, det, params=params)
        for m in MODES:
            tp, fp = match_doors(found[m], gt, tol_m / CELL_M)
            tot[m][0] += tp
            tot[m][1] += fp
        log(f"[doors] scene {seed} ({i + 1}/{len(seeds)}): {len(gt)} open doors; "
            + ", ".join(f"{m} {len(found[m])} reported" for m in MODES))
    rows = {}
    for m in MODES:
        tp, fp = tot[m]
        rows[m] = {"true_doors": n_gt, "reported": tp + fp, "correct": tp,
                   "precision": round(tp / max(tp + fp, 1), 4), "recall": round(tp / max(n_gt, 1), 4)}
    return {"scenes": seeds, "tol_m": tol_m, "width_range_m": [params.min_door_width_m, params.max_door_width_m],
            "modes": rows}


DOOR_SCORES = (0.35, 0.45, 0.55, 0.65, 0.75, 0.85)


def choose_door_score(det, seeds, scores=DOOR_SCORES, log=print) -> float:
    """The detector score from which a box counts as door evidence: the best fused-door F1 of the
    scan-sequence table over the *validation* scenes ``seeds`` (ties: the lower score). Chosen apart
    from the view operating point: a box good enough for view-level F1 is not always one whose
    jambs project onto a door (measurements: docs/DECISIONS.md 3.6)."""
    kept, best, best_f1 = det.door_score, float(scores[0]), -1.0
    try:
        for s in scores:
            det.door_score = float(s)
            r = door_table(det, seeds, log=lambda *_: None)["modes"]["fused"]
            f1 = 2 * r["precision"] * r["recall"] / max(r["precision"] + r["recall"], 1e-9)
            log(f"[door score] {s:.2f}: fused P {r['precision']:.3f} R {r['recall']:.3f} F1 {f1:.3f}")
            if f1 > best_f1 + 1e-9:
                best, best_f1 = float(s), f1
    finally:
        det.door_score = kept
    return best


def format_table(table: dict) -> str:
    lines = ["| doors from | true doors | reported | correct | precision | recall |",
             "|---|---:|---:|---:|---:|---:|"]
    for m, r in table["modes"].items():
        lines.append(f"| {m} | {r['true_doors']} | {r['reported']} | {r['correct']} | "
                     f"{r['precision']:.3f} | {r['recall']:.3f} |")
    return "\n".join(lines)
