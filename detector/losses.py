"""Training targets and losses of the two detector heads in ``detector.model``.

Boxes are ``float32[k, 4]`` (x0, y0, x1, y1) in pixels, labels ``int64[k]`` (0 open, 1 closed).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch.nn import functional as F

from detector.model import NUM_CLASSES, SCALE_SPLIT_PX, STRIDE, STRIDE_LARGE


def _box_peak(x0, y0, x1, y1, xs, ys):
    """A box on the output grid (cells): its size (w, h), centre (cx, cy), centre cell (ci, cj) and the
    anisotropic Gaussian ``g`` float[gh, gw] (sigma = size / 6, at least half a cell) peaking there."""
    gh, gw = ys.shape[0], xs.shape[1]
    w, h = max(x1 - x0, 0.25), max(y1 - y0, 0.25)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ci, cj = min(int(cy), gh - 1), min(int(cx), gw - 1)
    sx, sy = max(w / 6.0, 0.5), max(h / 6.0, 0.5)
    g = np.exp(-0.5 * (((xs - cj) / sx) ** 2 + ((ys - ci) / sy) ** 2))
    return w, h, cx, cy, ci, cj, g


def ignore_mask(ignored: list[np.ndarray], image_hw: tuple[int, int], stride: int = STRIDE) -> torch.Tensor:
    """float[N,1,H,W]: 0 on the output cells (``stride`` pixels) covered by an ignored box (too small
    to judge), else 1.

    Ignored boxes are neither positives nor negatives: the heat loss skips their cells, as AP does."""
    gh, gw = image_hw[0] // stride, image_hw[1] // stride
    care = np.ones((len(ignored), 1, gh, gw), np.float32)
    for i, bs in enumerate(ignored):
        for x0, y0, x1, y1 in np.asarray(bs, np.float32).reshape(-1, 4) / stride:
            care[i, 0, int(y0):int(np.ceil(y1)), int(x0):int(np.ceil(x1))] = 0.0
    return torch.from_numpy(care)


def split_ignored(boxes: list[np.ndarray], labels: list[np.ndarray], ignore: list[np.ndarray] | None):
    """(kept boxes, kept labels, ignored boxes) per image; ``ignore=None`` keeps every box."""
    if ignore is None:
        return list(boxes), list(labels), [np.zeros((0, 4), np.float32)] * len(boxes)
    kb, kl, ib = [], [], []
    for b, l, ig in zip(boxes, labels, ignore):
        b, ig = np.asarray(b, np.float32).reshape(-1, 4), np.asarray(ig, bool)
        kb.append(b[~ig]), kl.append(np.asarray(l)[~ig]), ib.append(b[ig])
    return kb, kl, ib


def centernet_targets(boxes: list[np.ndarray], labels: list[np.ndarray], image_hw: tuple[int, int]
                      ) -> dict[str, torch.Tensor]:
    """Dense targets on the output grid (stride ``STRIDE``) for a batch of N images.

    Returns ``heat`` float[N,2,H,W] (anisotropic Gaussian per box, sigma = box size / 6, peak 1 at the
    centre cell), ``size`` float[N,2,H,W] (log w, log h in cells), ``offset`` float[N,2,H,W]
    (centre - cell), ``mask`` float[N,H,W] (1 at each box's centre cell).
    """
    n = len(boxes)
    gh, gw = image_hw[0] // STRIDE, image_hw[1] // STRIDE
    heat = np.zeros((n, NUM_CLASSES, gh, gw), np.float32)
    size = np.zeros((n, 2, gh, gw), np.float32)
    offset = np.zeros((n, 2, gh, gw), np.float32)
    mask = np.zeros((n, gh, gw), np.float32)
    ys, xs = np.arange(gh, dtype=np.float32)[:, None], np.arange(gw, dtype=np.float32)[None, :]
    for i, (bs, ls) in enumerate(zip(boxes, labels)):
        for (x0, y0, x1, y1), lab in zip(np.asarray(bs, np.float32) / STRIDE, ls):
            w, h, cx, cy, ci, cj, g = _box_peak(x0, y0, x1, y1, xs, ys)
            heat[i, lab] = np.maximum(heat[i, lab], g)
            size[i, :, ci, cj] = np.log([w, h])
            offset[i, :, ci, cj] = (cx - cj, cy - ci)
            mask[i, ci, cj] = 1.0
    return {k: torch.from_numpy(v) for k, v in
            dict(heat=heat, size=size, offset=np.clip(offset, 0.0, 1.0), mask=mask).items()}


def ltrb_targets(boxes: list[np.ndarray], labels: list[np.ndarray], image_hw: tuple[int, int],
                 stride: int = STRIDE) -> dict[str, torch.Tensor]:
    """TTFNet-style dense targets on the ``stride`` grid: ``heat`` as in ``centernet_targets``; ``box``
    float[N,4,H,W] the GT box (xyxy, cells) of every cell inside a box's Gaussian (g >= 0.2, cell
    centre inside the box; smaller boxes win overlaps); ``weight`` float[N,H,W] = g / sum(g) per box
    (each box counts once)."""
    n = len(boxes)
    gh, gw = image_hw[0] // stride, image_hw[1] // stride
    heat = np.zeros((n, NUM_CLASSES, gh, gw), np.float32)
    box = np.zeros((n, 4, gh, gw), np.float32)
    weight = np.zeros((n, gh, gw), np.float32)
    ys, xs = np.arange(gh, dtype=np.float32)[:, None], np.arange(gw, dtype=np.float32)[None, :]
    for i, (bs, ls) in enumerate(zip(boxes, labels)):
        bs = np.asarray(bs, np.float32).reshape(-1, 4) / stride
        order = np.argsort(-(bs[:, 2] - bs[:, 0]) * (bs[:, 3] - bs[:, 1]), kind="stable")
        for (x0, y0, x1, y1), lab in zip(bs[order], np.asarray(ls)[order]):
            w, h, cx, cy, ci, cj, g = _box_peak(x0, y0, x1, y1, xs, ys)
            heat[i, lab] = np.maximum(heat[i, lab], g)
            inside = (xs + 0.5 > x0) & (xs + 0.5 < x1) & (ys + 0.5 > y0) & (ys + 0.5 < y1)
            area = (g >= 0.2) & inside
            area[ci, cj] = True
            box[i][:, area] = np.array([x0, y0, x1, y1], np.float32)[:, None]
            weight[i][area] = g[area] / g[area].sum()
    return {k: torch.from_numpy(v) for k, v in dict(heat=heat, box=box, weight=weight).items()}


def ltrb_boxes(ltrb: torch.Tensor) -> torch.Tensor:
    """[N,4,H,W] log edge distances -> [N,4,H,W] boxes xyxy in cells (from each cell's centre)."""
    n, _, gh, gw = ltrb.shape
    cy = torch.arange(gh, dtype=ltrb.dtype).view(1, gh, 1) + 0.5
    cx = torch.arange(gw, dtype=ltrb.dtype).view(1, 1, gw) + 0.5
    d = ltrb.clamp(-4.0, 4.0).exp()
    return torch.stack([cx - d[:, 0], cy - d[:, 1], cx + d[:, 2], cy + d[:, 3]], 1)


def ltrb_loss(out: dict[str, torch.Tensor], tgt: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """heat focal loss + 5 x weighted GIoU loss of the boxes decoded at every target cell."""
    heat = focal_loss(out["heat"], tgt["heat"], tgt.get("care"))
    m = tgt["weight"] > 0
    pred = ltrb_boxes(out["ltrb"]).permute(0, 2, 3, 1)[m]
    gt = tgt["box"].permute(0, 2, 3, 1)[m]
    w = tgt["weight"][m]
    nbox = w.sum().clamp(min=1.0)
    giou = torch.diagonal(generalized_iou(pred, gt)) if len(gt) else pred.sum(-1) * 0
    box = ((1 - giou) * w).sum() / nbox
    return {"loss": heat + 5.0 * box, "heat": heat, "giou": box}


def split_by_scale(boxes: list[np.ndarray], labels: list[np.ndarray], split_px: float = SCALE_SPLIT_PX):
    """Scale assignment of the two-level head: per image ``(small boxes, small labels, large boxes,
    large labels)``; a box is large when sqrt(w h) >= ``split_px`` pixels (it goes to stride 16)."""
    sb, sl, lb, ll = [], [], [], []
    for b, l in zip(boxes, labels):
        b, l = np.asarray(b, np.float32).reshape(-1, 4), np.asarray(l, np.int64)
        big = np.sqrt(np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)) >= split_px
        sb.append(b[~big]), sl.append(l[~big]), lb.append(b[big]), ll.append(l[big])
    return sb, sl, lb, ll


def pyramid_targets(boxes, labels, ignored, image_hw: tuple[int, int]) -> list[dict[str, torch.Tensor]]:
    """``ltrb_targets`` (+ ``care``) of the two levels: [stride 8 (small boxes), stride 16 (large)].

    Each box is a positive on its own level and background on the other (FCOS-style assignment);
    ignored boxes are neutral on both."""
    sb, sl, lb, ll = split_by_scale(boxes, labels)
    out = []
    for b, l, stride in ((sb, sl, STRIDE), (lb, ll, STRIDE_LARGE)):
        t = ltrb_targets(b, l, image_hw, stride)
        t["care"] = ignore_mask(ignored, image_hw, stride)
        out.append(t)
    return out


def pyramid_loss(out: dict[str, torch.Tensor], tgts: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Sum of ``ltrb_loss`` over the stride-8 (``heat`` / ``ltrb``) and stride-16 (``heat16`` / ``ltrb16``) levels."""
    a = ltrb_loss({"heat": out["heat"], "ltrb": out["ltrb"]}, tgts[0])
    b = ltrb_loss({"heat": out["heat16"], "ltrb": out["ltrb16"]}, tgts[1])
    return {"loss": a["loss"] + b["loss"], "heat": a["heat"] + b["heat"], "giou": a["giou"] + b["giou"]}


def focal_loss(logits: torch.Tensor, target: torch.Tensor, care: torch.Tensor | None = None) -> torch.Tensor:
    """CornerNet's penalty-reduced pixel focal loss (alpha 2, beta 4), normalised by the peak count.

    ``care`` float[N,1,H,W] (optional) zeroes the negative term on cells of ignored boxes."""
    p = torch.sigmoid(logits).clamp(1e-4, 1 - 1e-4)
    pos = target.eq(1.0).float()
    pos_loss = -torch.log(p) * (1 - p) ** 2 * pos
    neg_loss = -torch.log(1 - p) * p ** 2 * (1 - target) ** 4 * (1 - pos)
    if care is not None:
        neg_loss = neg_loss * care
    return (pos_loss.sum() + neg_loss.sum()) / pos.sum().clamp(min=1.0)


def centernet_loss(out: dict[str, torch.Tensor], tgt: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """heat focal loss + 1.0 x L1(log size) + 1.0 x L1(offset) at the centre cells."""
    m = tgt["mask"].unsqueeze(1)
    npos = m.sum().clamp(min=1.0)
    heat = focal_loss(out["heat"], tgt["heat"], tgt.get("care"))
    size = (F.l1_loss(out["size"], tgt["size"], reduction="none") * m).sum() / npos
    off = (F.l1_loss(out["offset"], tgt["offset"], reduction="none") * m).sum() / npos
    return {"loss": heat + size + off, "heat": heat, "size": size, "offset": off}


# ---------------------------------------------------------------------------------------------- DETR
def _cxcywh_to_xyxy(b: torch.Tensor) -> torch.Tensor:
    cx, cy, w, h = b.unbind(-1)
    return torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], -1)


def generalized_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise GIoU of xyxy boxes a [n,4], b [m,4] -> [n,m]."""
    area_a = (a[:, 2] - a[:, 0]).clamp(min=0) * (a[:, 3] - a[:, 1]).clamp(min=0)
    area_b = (b[:, 2] - b[:, 0]).clamp(min=0) * (b[:, 3] - b[:, 1]).clamp(min=0)
    lt = torch.max(a[:, None, :2], b[None, :, :2])
    rb = torch.min(a[:, None, 2:], b[None, :, 2:])
    inter = (rb - lt).clamp(min=0).prod(-1)
    union = area_a[:, None] + area_b[None, :] - inter
    iou = inter / union.clamp(min=1e-6)
    hull = (torch.max(a[:, None, 2:], b[None, :, 2:]) - torch.min(a[:, None, :2], b[None, :, :2])).prod(-1)
    return iou - (hull - union) / hull.clamp(min=1e-6)


def set_loss(out: dict[str, torch.Tensor], boxes: list[np.ndarray], labels: list[np.ndarray],
             image_hw: tuple[int, int], no_object_weight: float = 0.1) -> dict[str, torch.Tensor]:
    """DETR loss: Hungarian matching (cost = -p(class) + 5 L1 + 2 (1 - GIoU)), then CE + 5 L1 + 2 GIoU."""
    logits, pred = out["logits"], out["boxes"]
    n, q, _ = logits.shape
    scale = torch.tensor([image_hw[1], image_hw[0], image_hw[1], image_hw[0]], dtype=torch.float32)
    cls_target = torch.full((n, q), NUM_CLASSES, dtype=torch.int64)
    l1_terms, giou_terms = [], []
    for i in range(n):
        if len(labels[i]) == 0:
            continue
        gt = torch.as_tensor(np.asarray(boxes[i], np.float32)) / scale
        gt_cxcywh = torch.stack([(gt[:, 0] + gt[:, 2]) / 2, (gt[:, 1] + gt[:, 3]) / 2,
                                 gt[:, 2] - gt[:, 0], gt[:, 3] - gt[:, 1]], -1)
        lab = torch.as_tensor(np.asarray(labels[i], np.int64))
        prob = logits[i].softmax(-1)
        with torch.no_grad():
            cost = (-prob[:, lab] + 5 * torch.cdist(pred[i], gt_cxcywh, p=1)
                    - 2 * generalized_iou(_cxcywh_to_xyxy(pred[i]), gt))
        qi, gi = linear_sum_assignment(cost.numpy())
        qi, gi = torch.as_tensor(qi), torch.as_tensor(gi)
        cls_target[i, qi] = lab[gi]
        l1_terms.append(F.l1_loss(pred[i, qi], gt_cxcywh[gi], reduction="none").sum(-1))
        giou_terms.append(1 - torch.diag(generalized_iou(_cxcywh_to_xyxy(pred[i, qi]), gt[gi])))
    weight = torch.ones(NUM_CLASSES + 1)
    weight[NUM_CLASSES] = no_object_weight
    ce = F.cross_entropy(logits.reshape(-1, NUM_CLASSES + 1), cls_target.reshape(-1), weight=weight)
    nb = max(sum(len(t) for t in l1_terms), 1)
    l1 = torch.cat(l1_terms).sum() / nb if l1_terms else logits.sum() * 0
    giou = torch.cat(giou_terms).sum() / nb if giou_terms else logits.sum() * 0
    return {"loss": ce + 5 * l1 + 2 * giou, "ce": ce, "l1": l1, "giou": giou}
