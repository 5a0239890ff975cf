"""Segmentation and exploration metrics (host-side NumPy).

Segmentation scores follow Bormann et al., "Room segmentation: survey, implementation, and
analysis" (ICRA 2016), as used by the paper's Table I. With o(s, g) the number of pixels shared by
segment s and ground-truth room g (label 0 ignored on both sides; segments and rooms of <= min_px
pixels dropped):

- ``precision`` (per-room mean, "micro" in ipa_room_segmentation) = mean_s max_g o(s, g) / |s|
- ``recall`` (per-room mean) = mean_g max_s o(s, g) / |g|
- ``precision_area`` / ``recall_area`` (area-weighted, "macro") = sum of the maxima / total area
- ``iou`` = mean over rooms g of max_s |s n g| / |s u g| (best-match IoU)

|s| counts every pixel of the segment, also those outside any room; |g| every pixel of the room.
All scores are fractions in [0, 1]. Coverage (paper Sec. V-B) is explored & explorable over
explorable, and the same cell count times the cell area in m^2.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["segmentation_scores", "ipa_gt_labels", "coverage", "FREE_THRESHOLD_GT"]

FREE_THRESHOLD_GT = 250  # ipa GT images: room pixels are > 250 (the source's evaluation code)


def _check_label_image(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D label image [H, W], got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.integer) or a.dtype == bool):
        raise ValueError(f"{name}: expected an integer label image, got dtype {a.dtype}")
    if a.size and a.min() < 0:
        raise ValueError(f"{name}: labels must be >= 0 (0 = no room), got min {a.min()}")
    return a.astype(np.int64)


def _ids(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sorted distinct values, each pixel's index among them, flat) of an int label image: what
    ``np.unique(a, return_inverse=True)`` gives, by a lookup table when the ids are small."""
    flat = a.ravel()
    lo, hi = (int(flat.min()), int(flat.max())) if flat.size else (0, 0)
    if lo < 0 or hi > 4 * flat.size + 1024:
        ids, inv = np.unique(flat, return_inverse=True)
        return ids, inv.ravel()
    present = np.bincount(flat, minlength=hi + 1) > 0
    ids = np.flatnonzero(present)
    lut = np.cumsum(present) - 1
    return ids.astype(flat.dtype), lut[flat]


def _overlap_table(labels: np.ndarray, gt: np.ndarray, min_px: int):
    """Overlap counts o(s, g) of the kept segments (rows) and kept rooms (columns), with their sizes."""
    s_ids, s_inv = _ids(labels)
    g_ids, g_inv = _ids(gt)
    # one bincount over the pair codes (np.add.at took seconds on a 5 M-pixel building)
    table = np.bincount(s_inv * len(g_ids) + g_inv, minlength=len(s_ids) * len(g_ids))
    table = table.reshape(len(s_ids), len(g_ids)).astype(np.int64)
    s_size = table.sum(1)  # full segment sizes (pixels outside rooms included)
    g_size = table.sum(0)
    keep_s = (s_ids != 0) & (s_size > min_px)
    keep_g = (g_ids != 0) & (g_size > min_px)
    return table[np.ix_(keep_s, keep_g)], s_size[keep_s], g_size[keep_g]


def segmentation_scores(labels, gt, min_px: int = 100) -> dict:
    """Precision / recall / IoU of a segmentation against ground-truth rooms.

    Args:
      labels: int[H, W] segment ids, 0 = no segment.
      gt: int[H, W] ground-truth room ids, 0 = no room (e.g. from ``ipa_gt_labels``).
      min_px: segments and rooms with <= min_px pixels are ignored (Bormann et al.: 100).
    Returns:
      dict with ``precision``, ``recall``, ``precision_area``, ``recall_area``, ``iou`` (fractions in
      [0, 1]; 0.0 when there is no segment or no room) and ``n_segments``, ``n_rooms`` (kept counts).
    """
    labels = _check_label_image("labels", labels)
    gt = _check_label_image("gt", gt)
    if labels.shape != gt.shape:
        raise ValueError(f"shape mismatch: labels {labels.shape} vs gt {gt.shape}")
    table, s_size, g_size = _overlap_table(labels, gt, int(min_px))
    n_s, n_g = table.shape
    out = dict(precision=0.0, recall=0.0, precision_area=0.0, recall_area=0.0, iou=0.0,
               n_segments=int(n_s), n_rooms=int(n_g))
    if n_s == 0 or n_g == 0:
        return out
    best_per_segment = table.max(1)
    best_per_room = table.max(0)
    union = s_size[:, None] + g_size[None, :] - table
    out.update(
        precision=float(np.mean(best_per_segment / s_size)),
        recall=float(np.mean(best_per_room / g_size)),
        precision_area=float(best_per_segment.sum() / s_size.sum()),
        recall_area=float(best_per_room.sum() / g_size.sum()),
        iou=float(np.mean((table / union).max(0))),
    )
    return out


def ipa_gt_labels(gray, min_px: int = 100) -> np.ndarray:
    """Rooms of an ipa ``*_gt_segmentation.png``: 8-connected components of pixels > 250 with > min_px pixels.

    Args:
      gray: uint8[H, W] ground-truth image (rooms white, separated by drawn dark lines).
    Returns:
      int32[H, W], rooms numbered 1..N in raster order of their first pixel, 0 elsewhere.
    """
    gray = np.asarray(gray)
    if gray.ndim != 2:
        raise ValueError(f"ipa_gt_labels: expected a 2-D gray image [H, W], got shape {gray.shape}")
    comp, _ = ndimage.label(gray > FREE_THRESHOLD_GT, structure=np.ones((3, 3), bool))
    sizes = np.bincount(comp.ravel())
    keep = np.nonzero(sizes > min_px)[0]
    keep = keep[keep != 0]  # ndimage numbers components in raster order: deterministic
    relabel = np.zeros(len(sizes), np.int32)
    relabel[keep] = np.arange(1, len(keep) + 1, dtype=np.int32)
    return relabel[comp]


def coverage(explored, explorable, cell_m: float) -> tuple[float, float]:
    """Coverage ratio and covered area (paper Sec. V-B).

    Args:
      explored: bool[H, W] cells the robot has observed.
      explorable: bool[H, W] cells that could be observed (free space of the ground-truth map).
      cell_m: cell size in metres.
    Returns:
      (ratio, area_m2): |explored & explorable| / |explorable| and |explored & explorable| * cell_m^2.
    """
    explored = np.asarray(explored)
    explorable = np.asarray(explorable)
    if explored.shape != explorable.shape or explored.ndim != 2:
        raise ValueError(f"coverage: explored {explored.shape} and explorable {explorable.shape} "
                         "must be the same 2-D shape")
    if not cell_m > 0:
        raise ValueError(f"coverage: cell_m must be > 0 m, got {cell_m}")
    n_explorable = int(np.count_nonzero(explorable))
    if n_explorable == 0:
        raise ValueError("coverage: the explorable mask is empty")
    covered = int(np.count_nonzero(explored.astype(bool) & explorable.astype(bool)))
    return covered / n_explorable, covered * float(cell_m) ** 2
