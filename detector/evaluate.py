"""Detector metrics on rendered views of unseen scenes: AP50 per class, hard-negative false alarms.

``test_views()`` builds the test set: the procedural test seeds (``dataset.SPLIT_SEEDS["test"]``,
cluttered and not) plus, where the real maps are present, views of scenes extruded from the ipa
maps (``roomseg_jax.sim.maps_io``); a missing part is skipped with a message.
The door-extraction table lives in ``roomseg_jax.benchmarks.door_eval`` (above the detector: it runs the door extraction).
"""

from __future__ import annotations

import numpy as np

from detector.boxes import Detections, average_precision, box_iou
from detector.dataset import SPLIT_SEEDS, ViewSet, build_split, scene_views

TEST_VIEWS_PER_SCENE = 25
IPA_VIEWS_PER_MAP = 40
IPA_TEST_MAPS = ("lab_ipa", "lab_c_scan", "lab_b_scan", "office_a", "office_b", "lab_a_scan")


def counts_at(dets: list[Detections], views: ViewSet, score: float, cls: int = 0, iou: float = 0.5):
    """(true positives, false positives, missed) for class ``cls`` at a score threshold (ignored boxes neutral)."""
    tp = fp = fn = 0
    for d, b, l, ig in zip(dets, views.boxes, views.labels, views.ignore):
        sel = (d.labels == cls) & (d.scores >= score)
        g = b[l == cls]
        gi = ig[l == cls]
        m = box_iou(d.boxes[sel], g)
        taken = np.zeros(len(g), bool)
        for k in np.argsort(-d.scores[sel], kind="stable"):
            cand = np.where(taken, -1.0, m[k]) if len(g) else np.zeros(0)
            if len(g) and cand.max() >= iou:
                j = int(np.argmax(cand))
                taken[j] = True
                tp += int(not gi[j])
            elif not (len(g) and (m[k][gi] >= iou).any()):
                fp += 1
        fn += int((~taken & ~gi).sum())
    return tp, fp, fn


def hard_negative_false_rate(dets: list[Detections], views: ViewSet, score: float) -> float:
    """Fraction of hard-negative views holding an open-door detection with score >= ``score``."""
    idx = np.flatnonzero(views.hard_negative)
    if len(idx) == 0:
        return float("nan")
    hits = [bool(((dets[i].labels == 0) & (dets[i].scores >= score)).any()) for i in idx]
    return float(np.mean(hits))


def choose_accept_score(dets: list[Detections], views: ViewSet, max_hard_fp: float = 0.03) -> float:
    """Operating point on the *validation* views: the best open-door F1 among thresholds whose
    hard-negative false-alarm rate stays <= ``max_hard_fp``."""
    best, best_f1 = 0.9, -1.0
    for s in np.round(np.arange(0.2, 0.951, 0.05), 2):
        if hard_negative_false_rate(dets, views, s) > max_hard_fp:
            continue
        tp, fp, fn = counts_at(dets, views, s)
        f1 = 2 * tp / max(2 * tp + fp + fn, 1)
        if f1 > best_f1:
            best, best_f1 = float(s), f1
    return best


def choose_flip_test(det, views: ViewSet) -> bool:
    """Mirror-test inference on or off, whichever gives the higher open-door AP50 on the
    *validation* views (it doubles the inference cost, so it must earn its place)."""
    ap, kept = {}, det.flip_test
    for flip in (False, True):
        det.flip_test = flip
        dets = det.detect(views.images, min_score=0.01)
        ap[flip] = average_precision(dets, views.boxes, views.labels, 0, 0.5, views.ignore)
    det.flip_test = kept  # the caller decides; this only measures
    return bool(ap[True] > ap[False])


def view_metrics(det, views: ViewSet, accept_score: float | None = None) -> dict:
    """AP50 (open, closed), precision / recall of open doors and the hard-negative false-alarm
    rate at the operating point, and the counts they come from."""
    dets = det.detect(views.images, min_score=0.01)
    thr = det.accept_score if accept_score is None else accept_score
    tp, fp, fn = counts_at(dets, views, thr)
    out = {
        "views": int(len(views)),
        "open_boxes": int(sum(((l == 0) & ~i).sum() for l, i in zip(views.labels, views.ignore))),
        "closed_boxes": int(sum(((l == 1) & ~i).sum() for l, i in zip(views.labels, views.ignore))),
        "hard_negative_views": int(views.hard_negative.sum()),
        "ap50_open": average_precision(dets, views.boxes, views.labels, 0, 0.5, views.ignore),
        "ap50_closed": average_precision(dets, views.boxes, views.labels, 1, 0.5, views.ignore),
        "accept_score": float(thr),
        "open_precision": tp / max(tp + fp, 1),
        "open_recall": tp / max(tp + fn, 1),
        "hard_negative_false_open_rate": hard_negative_false_rate(dets, views, thr),
    }
    return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in out.items()}


def ipa_views(views_per_map: int = IPA_VIEWS_PER_MAP, log=print) -> ViewSet | None:
    """Views of scenes extruded from real ipa maps (furnished variant, doors cut where the GT
    separates rooms; ``maps_io.load_ipa``), or None with a message when the maps are absent."""
    from roomseg_jax import shared_data
    d = shared_data.ipa_maps_dir()
    if d is None:
        log(f"[eval] skipping extruded real maps: {shared_data.missing_message()}")
        return None
    from roomseg_jax.sim import maps_io
    sets = []
    for k, name in enumerate(IPA_TEST_MAPS):
        if not (d / f"{name}.png").is_file():
            log(f"[eval] skipping real map {name}: not in {d}")
            continue
        scene = maps_io.load_ipa(d / f"{name}.png", d / f"{name}_furnitures.png",
                                 d / f"{name}_gt_segmentation.png", seed=k)
        sets.append(scene_views(scene, 20000 + k, views_per_map, source=f"ipa:{name}"))
    return ViewSet.concat(sets) if sets else None


def test_views(log=print) -> ViewSet:
    """The test set: procedural test seeds (+ extruded real maps when present)."""
    parts = [build_split(SPLIT_SEEDS["test"], TEST_VIEWS_PER_SCENE, log=log)]
    try:
        real = ipa_views(log=log)
    except Exception as e:  # a broken loader must not cost the procedural figures; say so
        log(f"[eval] extruded real maps failed, skipped: {type(e).__name__}: {e}")
        real = None
    if real is not None:
        parts.append(real)
    return ViewSet.concat(parts)
