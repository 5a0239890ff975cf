"""Metrics: a hand-computed example, the definitions, and a cross-check against ../shared/checks/segeval.py."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from roomseg_jax.metrics import coverage, ipa_gt_labels, segmentation_scores

SEGEVAL = Path(__file__).resolve().parents[1].parent / "shared" / "checks" / "segeval.py"


def _hand_example():
    """4x8 map: room 1 = cols 0-3, room 2 = cols 4-7; segment 1 = cols 0-4, segment 2 = cols 5-6, col 7 unlabelled."""
    gt = np.zeros((4, 8), np.int32)
    gt[:, :4], gt[:, 4:] = 1, 2
    seg = np.zeros((4, 8), np.int32)
    seg[:, :5], seg[:, 5:7] = 1, 2
    return seg, gt


def test_hand_computed_example():
    seg, gt = _hand_example()
    s = segmentation_scores(seg, gt, min_px=0)
    # segment 1: 20 px, best overlap 16 (room 1); segment 2: 8 px, all in room 2
    assert s["precision"] == pytest.approx((16 / 20 + 8 / 8) / 2)  # 0.9
    assert s["precision_area"] == pytest.approx((16 + 8) / 28)
    # room 1: 16 px fully in segment 1; room 2: 16 px, best overlap 8 (segment 2)
    assert s["recall"] == pytest.approx((16 / 16 + 8 / 16) / 2)  # 0.75
    assert s["recall_area"] == pytest.approx((16 + 8) / 32)
    # IoU room 1 with segment 1: 16 / 20; room 2 with segment 2: 8 / 16
    assert s["iou"] == pytest.approx((0.8 + 0.5) / 2)
    assert (s["n_segments"], s["n_rooms"]) == (2, 2)


def test_perfect_segmentation_and_relabelling_invariance(rng):
    gt = rng.integers(0, 6, size=(40, 50))
    perm = np.array([0, 5, 3, 9, 1, 7])  # 0 stays 0; ids renamed
    s = segmentation_scores(perm[gt], gt, min_px=0)
    assert all(s[k] == pytest.approx(1.0) for k in ("precision", "recall", "precision_area", "recall_area", "iou"))


def test_one_segment_for_everything_has_full_recall():
    seg, gt = _hand_example()
    s = segmentation_scores(np.ones_like(seg), gt, min_px=0)
    assert s["recall"] == pytest.approx(1.0)
    assert s["precision"] == pytest.approx(0.5)


def test_small_segments_and_rooms_are_ignored():
    gt = np.zeros((30, 30), np.int32)
    gt[:, :15], gt[:, 15:] = 1, 2
    gt[0, 0] = 3  # a 1-px "room"
    seg = gt.copy()
    seg[:10, :10] = 4  # 100-px segment: <= 100 px, dropped
    s = segmentation_scores(seg, gt, min_px=100)
    assert (s["n_segments"], s["n_rooms"]) == (2, 2)
    assert s["precision"] == pytest.approx(1.0)
    # room 1 has 449 px (the 1-px room 3 taken out), 99 of them went to the dropped segment
    assert s["recall"] == pytest.approx((350 / 449 + 450 / 450) / 2)


def test_empty_segmentation_scores_zero():
    seg, gt = _hand_example()
    s = segmentation_scores(np.zeros_like(seg), gt, min_px=0)
    assert s["precision"] == 0.0 and s["recall"] == 0.0 and s["n_segments"] == 0


def test_bad_inputs_raise_clear_errors():
    seg, gt = _hand_example()
    with pytest.raises(ValueError, match="shape mismatch"):
        segmentation_scores(seg, gt[:, :7])
    with pytest.raises(ValueError, match="integer"):
        segmentation_scores(seg.astype(float), gt)
    with pytest.raises(ValueError, match=">= 0"):
        segmentation_scores(seg - 1, gt)
    with pytest.raises(ValueError, match="same 2-D shape"):
        coverage(np.ones((3, 3), bool), np.ones((3, 4), bool), 0.05)


def test_ipa_gt_labels_definition():
    g = np.full((20, 40), 0, np.uint8)
    g[1:12, 1:12] = 255   # 121 px room
    g[1:12, 14:24] = 255  # 110 px room
    g[14:19, 30:35] = 255  # 25 px: too small
    g[13, 12] = 255       # diagonal bridge of one pixel, does not touch either room
    lab = ipa_gt_labels(g)
    assert lab.dtype == np.int32
    assert set(np.unique(lab)) == {0, 1, 2}
    assert (lab == 1).sum() == 121 and (lab == 2).sum() == 110
    assert lab[1, 1] == 1  # raster order of first pixel
    g[12, 12] = 255  # touches room 1 diagonally at (11, 11)
    g[12, 13] = 255  # touches room 2 diagonally at (11, 14): the two rooms are now one component
    assert set(np.unique(ipa_gt_labels(g))) == {0, 1}


def test_coverage_ratio_and_area():
    explorable = np.zeros((10, 10), bool)
    explorable[:, :5] = True  # 50 cells
    explored = np.zeros((10, 10), bool)
    explored[:, 3:8] = True  # 20 explorable cells observed, 30 outside
    ratio, area = coverage(explored, explorable, 0.05)
    assert ratio == pytest.approx(0.4)
    assert area == pytest.approx(20 * 0.05 ** 2)


def _load_segeval():
    if not SEGEVAL.is_file():
        pytest.skip(f"independent scorer not found at {SEGEVAL} (../shared absent)")
    spec = importlib.util.spec_from_file_location("segeval_independent", SEGEVAL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _compare(mine, theirs):
    for k_mine, k_theirs in (("precision", "precision_micro"), ("recall", "recall_micro"),
                             ("precision_area", "precision_macro"), ("recall_area", "recall_macro")):
        assert 100 * mine[k_mine] == pytest.approx(theirs[k_theirs], abs=1e-9), k_mine
    assert (mine["n_segments"], mine["n_rooms"]) == (theirs["n_seg"], theirs["n_gt"])


def test_agrees_with_independent_scorer_on_random_labels(rng):
    segeval = _load_segeval()
    for _ in range(5):
        gt = np.repeat(np.repeat(rng.integers(0, 5, size=(8, 10)), 12, 0), 12, 1)
        seg = np.repeat(np.repeat(rng.integers(0, 7, size=(16, 20)), 6, 0), 6, 1)
        _compare(segmentation_scores(seg, gt), segeval.score(seg, gt))


def test_agrees_with_independent_scorer_on_a_real_map(ipa_maps_dir, tmp_path):
    import cv2
    segeval = _load_segeval()
    gt_path = str(ipa_maps_dir / "lab_ipa_gt_segmentation.png")
    gt_mine = ipa_gt_labels(cv2.imread(gt_path, cv2.IMREAD_GRAYSCALE))
    gt_theirs = segeval.load_gt(gt_path, "ipa")
    np.testing.assert_array_equal(gt_mine, gt_theirs)
    # a crude segmentation: the GT rooms cut into vertical bands
    seg = gt_mine * 4 + (np.arange(gt_mine.shape[1])[None, :] // 150) % 4
    seg[gt_mine == 0] = 0
    np.save(tmp_path / "seg.npy", seg)
    _compare(segmentation_scores(seg, gt_mine), segeval.score(segeval.load_seg(str(tmp_path / "seg.npy")), gt_theirs))


def test_overlap_table_equals_the_unique_and_add_at_reference():
    """The bincount overlap table (small ids by a lookup, large ids by np.unique) equals the plain
    np.unique + np.add.at table on fresh random label images, kept rows and columns and sizes alike."""
    from roomseg_jax.metrics import _overlap_table

    def reference(labels, gt, min_px):
        s_ids, s_inv = np.unique(labels, return_inverse=True)
        g_ids, g_inv = np.unique(gt, return_inverse=True)
        table = np.zeros((len(s_ids), len(g_ids)), np.int64)
        np.add.at(table, (s_inv.ravel(), g_inv.ravel()), 1)
        s_size, g_size = table.sum(1), table.sum(0)
        keep_s, keep_g = (s_ids != 0) & (s_size > min_px), (g_ids != 0) & (g_size > min_px)
        return table[np.ix_(keep_s, keep_g)], s_size[keep_s], g_size[keep_g]

    rng = np.random.default_rng()
    for high in (7, 40, 10 ** 9):                     # the last: ids far above the pixel count
        labels = rng.choice(rng.integers(0, high, 12), size=(60, 70)).astype(np.int64)
        gt = rng.integers(0, 9, size=(60, 70)).astype(np.int64)
        for got, want in zip(_overlap_table(labels, gt, 20), reference(labels, gt, 20)):
            np.testing.assert_array_equal(got, want)
