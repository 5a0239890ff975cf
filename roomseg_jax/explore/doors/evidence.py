"""The device half of door extraction, batched over every agent that finished a scan.

For B agents with V views each (one 360-degree scan):

1. one detector call on all ``B * V`` RGB views (torch, host; ``detector.DoorDetector``);
2. each accepted open-door box -> a *jamb mask*: two narrow strips over the box's left and right
   edges at mid height, keeping only the pixels within ``jamb_depth_tol_m`` of the strip's nearest
   depth (the jamb, not the room seen through the opening);
3. device, one jit call: paper Eq. 2 for every mask (``kernels.project_masked_depth``, vmapped) ->
   per agent a float32[H, W] score map (best box score of the masks landing in each cell),
   computed on the window of the map the agent's scan can reach (``scan_windows``);
4. device, one jit call: stage-1 ray-gap candidates for every agent (``kernels.door_candidates``).

``roomseg_jax.explore.doors.extraction.extract_doors`` then works per episode on the host with these arrays.
Box counts are padded to ``box_bucket`` times a power of two, agent counts to a power of two, so the
jitted kernels compile a few times only (:func:`warm_up` compiles the common ones ahead).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.config import EvidenceParams
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.kernels.door_candidates import door_candidates
from roomseg_jax.kernels.projection import project_masked_depth
from roomseg_jax.sim.scene import CELL_M

OPEN_DOOR = 0


@dataclasses.dataclass
class ScanEvidence:
    """One agent's door evidence from one scan."""

    ray_points: np.ndarray    # float32[R, 2] stage-1 candidates (row, col), cells
    ray_valid: np.ndarray     # bool[R]
    vision_score: np.ndarray  # float32[H, W] best accepted open-door score projecting into each cell
    detections: list          # V detector.Detections (all classes, score >= accept)


def jamb_mask(box: np.ndarray, depth_m: np.ndarray, params: EvidenceParams) -> np.ndarray:
    """bool[h, w]: the two jamb strips of one box (xyxy pixels), cut to the near pixels by depth."""
    h, w = depth_m.shape
    x0, y0, x1, y1 = (float(v) for v in box)
    sw = max(2, int(round(params.strip_frac * (x1 - x0))))
    r0 = int(np.clip(np.floor(y0 + params.rows[0] * (y1 - y0)), 0, h - 1))
    r1 = int(np.clip(np.ceil(y0 + params.rows[1] * (y1 - y0)), r0 + 1, h))
    mask = np.zeros((h, w), bool)
    for c0, c1 in ((int(x0) - sw // 2, int(x0) + sw), (int(np.ceil(x1)) - sw, int(np.ceil(x1)) + sw // 2)):
        c0, c1 = max(c0, 0), min(c1, w)
        if c1 <= c0:
            continue
        strip = depth_m[r0:r1, c0:c1]
        ok = np.isfinite(strip) & (strip > 0)
        if not ok.any():
            continue
        near = strip[ok].min()
        mask[r0:r1, c0:c1] = ok & (strip <= near + params.jamb_depth_tol_m)
    return mask


@functools.partial(jax.jit, static_argnames=("camera", "map_shape", "n_agents", "sensor_range_m"))
def _vision_scores(masks, depth, poses, scores, agent, origins, *, camera, map_shape, n_agents, sensor_range_m):
    """masks bool[K,h,w], depth float32[K,h,w], poses float32[K,3], scores float32[K], agent int32[K],
    origins int32[B,2] -> float32[B,H,W]: per agent and cell of its window (``map_shape`` cells from
    its origin) the best score of the masks projecting there."""
    counts = jax.vmap(lambda m, d, p, o: project_masked_depth(m, d, p, camera, map_shape, sensor_range_m=sensor_range_m,
                                                              origin=o))(masks, depth, poses, origins[agent])
    per_mask = jnp.where(counts >= 1.0, scores[:, None, None], 0.0)
    best = jax.ops.segment_max(per_mask, agent, num_segments=n_agents)
    return jnp.maximum(best, 0.0)  # agents without boxes: -inf -> 0


def scan_windows(view_poses: np.ndarray, map_shape: tuple[int, int], camera: CameraIntrinsics,
                 sensor_range_m: float, cell_m: float = CELL_M) -> tuple[np.ndarray, tuple[int, int]]:
    """(origins int32[B, 2], (rows, cols)): a window of the map per agent that holds every cell its
    scan's views (view_poses float32[B, V, 3]) can project a point into (``sensor_range_m`` of
    planar depth, the frame's width at that depth), or the whole map (origins 0) when one does not
    fit. A scan turns in place, so its window is a few metres across, not the building."""
    h, w = map_shape
    x_max = float(np.abs(camera.column_tangents()).max())
    reach = int(np.ceil(sensor_range_m / cell_m * np.sqrt(1.0 + x_max * x_max))) + 2
    size = 2 * reach + 8   # room for views a few cells apart (noise); a wider spread: the whole map
    if size >= h or size >= w:
        return np.zeros((len(view_poses), 2), np.int32), (h, w)
    if not np.all(np.isfinite(view_poses[..., :2])):
        return np.zeros((len(view_poses), 2), np.int32), (h, w)
    lo = np.floor(view_poses[..., :2].min(1)).astype(np.int64) - reach
    hi = np.floor(view_poses[..., :2].max(1)).astype(np.int64) + reach + 1
    if np.any(hi - lo > size):
        return np.zeros((len(view_poses), 2), np.int32), (h, w)
    origins = np.clip(lo, 0, np.array([h - size, w - size]))
    return origins.astype(np.int32), (size, size)


@functools.partial(jax.jit, static_argnames=("n_rays", "max_range", "gap", "free_radius"))
def _ray_candidates(free, origins, *, n_rays, max_range, gap, free_radius):
    return jax.vmap(lambda f, o: door_candidates(f, o, n_rays=n_rays, max_range=max_range, gap=gap,
                                                 free_radius=free_radius))(free, origins)


def scan_evidence(detector, rgb: np.ndarray, depth_m: np.ndarray, view_poses: np.ndarray,
                  free: np.ndarray, robot_rc: np.ndarray, camera: CameraIntrinsics, sensor_range_m: float,
                  accept_score: float | None = None, params: EvidenceParams = EvidenceParams()
                  ) -> list[ScanEvidence]:
    """Door evidence of B agents' scans in one batch.

    rgb uint8[B,V,h,w,3], depth_m float32[B,V,h,w], view_poses float32[B,V,3] (cells, rad),
    free bool[B,H,W] (the scan's free cells), robot_rc float32[B,2]; ``camera`` and
    ``sensor_range_m`` (door points beyond it are dropped) are the world's. ``detector`` may be None
    (rays only: empty vision scores). Boxes count from ``accept_score`` (default: the detector's
    ``door_score``, else its ``accept_score``). Returns B ``ScanEvidence``.
    """
    B, V = rgb.shape[:2]
    H, W = free.shape[1:]
    if depth_m.shape[:2] != (B, V) or view_poses.shape != (B, V, 3) or free.shape[0] != B:
        raise ValueError(f"scan_evidence: batch shapes disagree: rgb {rgb.shape}, depth {depth_m.shape}, "
                         f"poses {view_poses.shape}, free {free.shape}")
    if detector is not None and accept_score is None:  # the detector's door operating point, if it has one
        accept_score = getattr(detector, "door_score", None)
    dets = (detector.detect(rgb.reshape(B * V, *rgb.shape[2:]), min_score=accept_score)
            if detector is not None else [None] * (B * V))
    masks, views, scores = [], [], []
    for i, d in enumerate(dets):
        if d is None:
            continue
        for box, s, lab in zip(d.boxes, d.scores, d.labels):
            if lab == OPEN_DOOR:
                m = jamb_mask(box, depth_m.reshape(B * V, *depth_m.shape[2:])[i], params)
                if m.any():
                    masks.append(m), views.append(i), scores.append(s)
    vision = np.zeros((B, H, W), np.float32)
    nb = padded_agents(B)
    if masks:
        k = len(masks)
        pad = padded_boxes(k, params.box_bucket) - k
        m = np.concatenate([np.stack(masks), np.zeros((pad, *masks[0].shape), bool)])
        v = np.asarray(views + [0] * pad)
        flat_depth = depth_m.reshape(B * V, *depth_m.shape[2:])
        # each agent's masks are projected into its scan's window only (same scores, a fraction of
        # the cost on a big map), then written into the whole map
        origins, size = scan_windows(view_poses, (H, W), camera, sensor_range_m)
        origins = np.concatenate([origins, np.zeros((nb - B, 2), np.int32)])  # pad agents: no masks
        win = np.asarray(_vision_scores(
            m, flat_depth[v], view_poses.reshape(B * V, 3)[v], np.asarray(scores + [0.0] * pad, np.float32),
            (v // V).astype(np.int32), origins, camera=camera, map_shape=size, n_agents=nb,
            sensor_range_m=sensor_range_m))
        for b, (r0, c0) in enumerate(origins[:B]):
            vision[b, r0:r0 + size[0], c0:c0 + size[1]] = win[b]
    free_in = np.zeros((nb, H, W), bool)       # pad agents: no free cell, no candidate
    free_in[:B] = free
    rc = np.zeros((nb, 2), np.float32)
    rc[:B] = robot_rc
    pts, valid = _ray_candidates(free_in, rc, n_rays=params.n_rays, max_range=params.max_range, gap=params.gap,
                                 free_radius=params.free_radius)
    pts, valid = np.asarray(pts), np.asarray(valid)
    return [ScanEvidence(pts[b], valid[b], vision[b], dets[b * V:(b + 1) * V]) for b in range(B)]


def padded_agents(n: int) -> int:
    """The agent count the device calls see for ``n`` scans: the next power of two (few compiled
    shapes however many agents finish a scan together; the pad agents have no masks, no free cells)."""
    return 1 << (int(n) - 1).bit_length()


def padded_boxes(k: int, bucket: int) -> int:
    """The mask count the projection sees for ``k`` accepted boxes: ``bucket`` times the next power of
    two of ``k / bucket`` (zero masks with score 0 as padding: they project nowhere)."""
    return bucket * padded_agents(-(-int(k) // bucket))


def warm_up(nb: int, map_shape: tuple[int, int], view_shape: tuple[int, int], views: int, camera: CameraIntrinsics,
            sensor_range_m: float, params: EvidenceParams = EvidenceParams()) -> None:
    """Compiles the two device calls of :func:`scan_evidence` for ``nb`` agents (a power of two) on
    ``map_shape`` maps, the projection at the first box bucket (``BatchRunner.precompile``)."""
    h, w = map_shape
    poses = np.zeros((nb, views, 3), np.float32)
    poses[..., :2] = (h / 2, w / 2)
    origins, size = scan_windows(poses, map_shape, camera, sensor_range_m)
    k = params.box_bucket
    jax.block_until_ready(_vision_scores(
        np.zeros((k, *view_shape), bool), np.zeros((k, *view_shape), np.float32), np.zeros((k, 3), np.float32),
        np.zeros(k, np.float32), np.zeros(k, np.int32), origins, camera=camera, map_shape=size, n_agents=nb,
        sensor_range_m=sensor_range_m))
    jax.block_until_ready(_ray_candidates(np.zeros((nb, h, w), bool), np.zeros((nb, 2), np.float32),
                                          n_rays=params.n_rays, max_range=params.max_range, gap=params.gap,
                                          free_radius=params.free_radius))
