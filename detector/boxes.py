"""Box utilities on the host (NumPy): IoU, greedy NMS, decoding the heads, VOC-style average precision.

Boxes are ``float32[k, 4]`` (x0, y0, x1, y1) in pixels; x is the image column, y the row.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch.nn import functional as F

from detector.model import NUM_CLASSES, STRIDE, STRIDE_LARGE


@dataclasses.dataclass(frozen=True)
class Detections:
    """Detections of one image: ``boxes`` float32[k,4] xyxy pixels, ``scores`` float32[k] in [0, 1]
    (descending), ``labels`` int64[k] (0 = open door, 1 = closed door)."""

    boxes: np.ndarray
    scores: np.ndarray
    labels: np.ndarray

    def __len__(self) -> int:
        return len(self.scores)

    def select(self, keep: np.ndarray) -> "Detections":
        return Detections(self.boxes[keep], self.scores[keep], self.labels[keep])


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU, a [n,4], b [m,4] -> float32 [n,m]."""
    a, b = np.asarray(a, np.float32).reshape(-1, 4), np.asarray(b, np.float32).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0, None).prod(-1)
    area = lambda x: np.clip(x[:, 2] - x[:, 0], 0, None) * np.clip(x[:, 3] - x[:, 1], 0, None)
    union = area(a)[:, None] + area(b)[None, :] - inter
    return (inter / np.maximum(union, 1e-6)).astype(np.float32)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Greedy non-maximum suppression. Returns kept indices, best score first.

    A suppressed box is skipped and the scan goes on (the original stopped at the first rejected box).
    """
    order = np.argsort(-scores, kind="stable")
    keep, suppressed = [], np.zeros(len(order), bool)
    iou = box_iou(boxes[order], boxes[order])
    for i in range(len(order)):
        if suppressed[i]:
            continue
        keep.append(order[i])
        suppressed |= iou[i] > iou_threshold
    return np.asarray(keep, np.int64)


def _level_peaks(heat_logits: torch.Tensor, max_dets: int):
    """Heat-map peaks (3x3 max-pool) of one level: top-k (scores, classes, cell indices), each [N, k]."""
    heat = torch.sigmoid(heat_logits)
    peaks = heat * (F.max_pool2d(heat, 3, 1, 1) == heat)
    n, c, gh, gw = peaks.shape
    scores, idx = peaks.reshape(n, -1).topk(min(max_dets, c * gh * gw))
    return scores, idx // (gh * gw), idx % (gh * gw)


def decode_centernet(out: dict[str, torch.Tensor], max_dets: int, min_score: float,
                     image_hw: tuple[int, int], nms_iou: float = 0.6) -> list[Detections]:
    """Heat-map peaks (3x3 max-pool) of every level -> top-k boxes per image, class-agnostic NMS
    (which also removes a door found on both levels), clipped to the image."""
    from detector.losses import ltrb_boxes
    levels = [("heat", "ltrb", STRIDE)] + ([("heat16", "ltrb16", STRIDE_LARGE)] if "heat16" in out else [])
    all_scores, all_cls, all_boxes = [], [], []
    for heat_key, reg_key, stride in levels:
        scores, cls, cell = _level_peaks(out[heat_key], max_dets)
        n = scores.shape[0]
        if reg_key in out:
            cand = ltrb_boxes(out[reg_key]).reshape(n, 4, -1)
            boxes = cand.gather(2, cell[:, None].expand(-1, 4, -1)).permute(0, 2, 1) * stride
        else:
            gw = out[heat_key].shape[-1]
            ci, cj = cell // gw, cell % gw
            size = out["size"].reshape(n, 2, -1).gather(2, cell[:, None].expand(-1, 2, -1)).exp()
            off = out["offset"].reshape(n, 2, -1).gather(2, cell[:, None].expand(-1, 2, -1))
            cx, cy = (cj + off[:, 0]) * stride, (ci + off[:, 1]) * stride
            w, h = size[:, 0] * stride, size[:, 1] * stride
            boxes = torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], -1)
        all_scores.append(scores), all_cls.append(cls), all_boxes.append(boxes)
    scores, cls, boxes = torch.cat(all_scores, 1), torch.cat(all_cls, 1), torch.cat(all_boxes, 1)
    lim = torch.tensor([image_hw[1], image_hw[0], image_hw[1], image_hw[0]], dtype=boxes.dtype)
    boxes = torch.minimum(boxes.clamp(min=0), lim)
    return [_finish(b, s, l, min_score, nms_iou, max_dets) for b, s, l in
            zip(boxes.numpy(), scores.numpy(), cls.numpy())]


def decode_set(out: dict[str, torch.Tensor], min_score: float, image_hw: tuple[int, int],
               nms_iou: float = 0.6) -> list[Detections]:
    """DETR outputs -> per query the best real class and its probability; boxes in pixels."""
    prob = out["logits"].softmax(-1)[..., :NUM_CLASSES]
    scores, cls = prob.max(-1)
    b = out["boxes"]
    sx, sy = image_hw[1], image_hw[0]
    boxes = torch.stack([(b[..., 0] - b[..., 2] / 2) * sx, (b[..., 1] - b[..., 3] / 2) * sy,
                         (b[..., 0] + b[..., 2] / 2) * sx, (b[..., 1] + b[..., 3] / 2) * sy], -1)
    lim = torch.tensor([sx, sy, sx, sy], dtype=boxes.dtype)
    boxes = torch.minimum(boxes.clamp(min=0), lim)
    return [_finish(bb, s, l, min_score, nms_iou) for bb, s, l in
            zip(boxes.numpy(), scores.numpy(), cls.numpy())]


def _finish(boxes, scores, labels, min_score, nms_iou, max_dets: int | None = None) -> Detections:
    ok = scores >= min_score
    d = Detections(boxes[ok].astype(np.float32), scores[ok].astype(np.float32), labels[ok].astype(np.int64))
    return d.select(nms(d.boxes, d.scores, nms_iou)[:max_dets]) if len(d) else d


def average_precision(dets: list[Detections], gt_boxes: list[np.ndarray], gt_labels: list[np.ndarray],
                      cls: int = 0, iou_threshold: float = 0.5,
                      gt_ignore: list[np.ndarray] | None = None) -> float:
    """VOC all-point interpolated AP of class ``cls`` over a set of images.

    Each ground-truth box is matched to at most one detection (best score first, IoU >= threshold);
    a detection matching an ignored box (too small, ``gt_ignore``) counts neither as TP nor FP.
    Returns NaN when there is no (non-ignored) ground-truth box of the class.
    """
    records, n_gt = [], 0
    for i, d in enumerate(dets):
        gmask = np.asarray(gt_labels[i]) == cls
        g = np.asarray(gt_boxes[i], np.float32).reshape(-1, 4)[gmask]
        ign = (np.zeros(len(g), bool) if gt_ignore is None else np.asarray(gt_ignore[i], bool)[gmask])
        n_gt += int((~ign).sum())
        sel = d.labels == cls
        boxes, scores = d.boxes[sel], d.scores[sel]
        order = np.argsort(-scores, kind="stable")
        iou = box_iou(boxes[order], g)
        taken = np.zeros(len(g), bool)
        for k, j in enumerate(order):
            if len(g):
                cand = np.where(~taken, iou[k], -1.0)
                best = int(np.argmax(cand))
                if cand[best] >= iou_threshold:
                    taken[best] = True
                    if not ign[best]:
                        records.append((scores[j], 1))
                    continue
                if len(g) and (iou[k][ign] >= iou_threshold).any():
                    continue  # overlaps an ignored box already taken: neutral
            records.append((scores[j], 0))
    if n_gt == 0:
        return float("nan")
    if not records:
        return 0.0
    rec = np.array(sorted(records, key=lambda r: -r[0]))
    tp = np.cumsum(rec[:, 1])
    fp = np.cumsum(1 - rec[:, 1])
    recall = tp / n_gt
    precision = tp / np.maximum(tp + fp, 1e-9)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    steps = np.where(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[steps + 1] - mrec[steps]) * mpre[steps + 1]))
