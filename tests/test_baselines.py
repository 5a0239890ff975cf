"""Offline segmenters: synthetic maps with known rooms, the Voronoi doorway cut, and the furniture effect on real maps."""

from __future__ import annotations

import numpy as np
import pytest

from roomseg_jax.baselines._regions import grow_labels, relabel_in_raster_order
from roomseg_jax.baselines._voronoi_merge import neighbour_statistics
from roomseg_jax.baselines.offline import SEGMENTER_NAMES, get_segmenter
from roomseg_jax.metrics import segmentation_scores

RES_M = 0.05


def two_rooms(door_px: int = 18, room_px: int = 80):
    """Two square rooms (room_px cells a side) side by side, a 3-cell wall between them with one door.

    Returns (free bool[H, W], gt int32[H, W], wall_col, door_rows)."""
    h, w = room_px + 6, 2 * room_px + 9
    free = np.zeros((h, w), bool)
    free[3:h - 3, 3:w - 3] = True
    wall = 3 + room_px
    free[:, wall:wall + 3] = False
    r0 = h // 2 - door_px // 2
    free[r0:r0 + door_px, wall:wall + 3] = True
    gt = np.zeros((h, w), np.int32)
    gt[3:h - 3, 3:wall], gt[3:h - 3, wall + 3:w - 3] = 1, 2
    return free, gt, wall, (r0, r0 + door_px)


def corridor_offices(n_offices: int = 5):
    """A 1.85 m corridor along the bottom, n offices of about 4 m x 4 m above it, 0.9 m doors (128 x 82n+3 cells)."""
    h, w = 128, 82 * n_offices + 3
    free = np.zeros((h, w), bool)
    gt = np.zeros((h, w), np.int32)
    free[3:125, 3:w - 3] = True
    free[85:88, :] = False  # wall between the offices and the corridor
    gt[88:125, 3:w - 3] = n_offices + 1
    for k in range(n_offices):
        c0 = 3 + 82 * k  # office k spans cols c0 .. c0 + 78, then a 3-cell wall
        if k:
            free[:88, c0 - 3:c0] = False
        gt[3:85, c0:c0 + 79] = k + 1
        free[85:88, c0 + 30:c0 + 48] = True  # door
    return free, gt


@pytest.fixture(scope="module")
def offices():
    return corridor_offices()  # 128 x 413 cells, about 118 m^2 (more than the 47 m^2 room limit of the erosion)


@pytest.mark.parametrize("method", SEGMENTER_NAMES)
def test_output_contract_on_a_synthetic_map(method, offices):
    free, _ = offices
    labels = get_segmenter(method)(free, RES_M)
    assert labels.dtype == np.int32 and labels.shape == free.shape
    assert labels.min() == 0 and not labels[~free].any(), "labels only on free cells"
    ids = np.unique(labels[labels > 0])
    np.testing.assert_array_equal(ids, np.arange(1, len(ids) + 1))  # numbered 1..N
    np.testing.assert_array_equal(labels, get_segmenter(method)(free.copy(), RES_M))  # deterministic


@pytest.mark.parametrize("method", SEGMENTER_NAMES)
def test_finds_the_offices_and_the_corridor(method, offices):
    free, gt = offices
    s = segmentation_scores(get_segmenter(method)(free, RES_M), gt)
    assert s["precision"] > 0.9 and s["recall"] > 0.9, s


@pytest.mark.parametrize("method", SEGMENTER_NAMES)
def test_works_on_a_partly_explored_map(method, offices):
    """An exploration map: the right office and part of the corridor unknown (not free)."""
    free, gt = offices
    explored = free.copy()
    explored[:, 328:] = False  # the fifth office and the corridor's end
    labels = get_segmenter(method)(explored, RES_M)
    assert not labels[~explored].any()
    s = segmentation_scores(labels, np.where(explored, gt, 0))
    assert s["n_rooms"] == 5 and s["precision"] > 0.85, s


def test_voronoi_cuts_at_the_doorway():
    free, gt, wall, (d0, d1) = two_rooms()
    labels = get_segmenter("voronoi")(free, RES_M)
    s = segmentation_scores(labels, gt)
    assert s["n_segments"] == 2 and s["precision"] > 0.98 and s["recall"] > 0.98, s
    # the border between the two segments lies inside the door opening (wall cols wall..wall+2, +-3 cells)
    a, b = labels[:, :-1], labels[:, 1:]
    rows, cols = np.nonzero((a > 0) & (b > 0) & (a != b))
    assert len(cols) > 0
    assert cols.min() >= wall - 3 and cols.max() <= wall + 5
    assert rows.min() >= d0 and rows.max() < d1


def test_voronoi_keeps_a_wide_opening_as_one_room():
    """A 3 m opening between the two halves is no door: the two halves stay one segment."""
    free, gt, _, _ = two_rooms(door_px=60)
    s = segmentation_scores(get_segmenter("voronoi")(free, RES_M), np.where(gt > 0, 1, 0))
    assert s["n_segments"] == 1, s


@pytest.mark.parametrize("method", SEGMENTER_NAMES)
def test_bad_input_is_refused(method):
    with pytest.raises(ValueError, match="bool"):
        get_segmenter(method)(np.ones((20, 20), np.uint8), RES_M)
    with pytest.raises(ValueError, match="2-D"):
        get_segmenter(method)(np.ones((2, 20, 20), bool), RES_M)
    with pytest.raises(ValueError, match="resolution_m"):
        get_segmenter(method)(np.ones((20, 20), bool), 0.0)
    with pytest.raises(ValueError, match="unknown segmentation method"):
        get_segmenter("watershed")


def test_grow_labels_is_geodesic():
    """Growth goes around walls, not through them: a cell next to seed 1 across a wall gets seed 2."""
    free = np.ones((10, 10), bool)
    free[:8, 5] = False  # wall with a gap at the bottom
    seeds = np.zeros((10, 10), np.int32)
    seeds[0, 0], seeds[0, 9] = 1, 2
    grown = grow_labels(seeds, free)
    assert grown[0, 6] == 2 and grown[0, 4] == 1 and grown[5, 5] == 0
    assert (grown[free] > 0).all()


def test_relabel_in_raster_order():
    lab = np.array([[0, 7, 7], [3, 3, 0], [9, 0, 0]])
    np.testing.assert_array_equal(relabel_in_raster_order(lab), [[0, 1, 1], [2, 2, 0], [3, 0, 0]])


def test_neighbour_statistics_counts_distinct_border_pixels():
    lab = np.array([[1, 1, 2],
                    [1, 1, 2],
                    [0, 0, 2]])
    st = neighbour_statistics(lab)
    # segment 1 touches the three pixels of segment 2 and, padded, 5 outside + 2 zero pixels = wall
    assert st[1][2] == 3
    assert st[1][0] == 2 + 7  # two 0-pixels inside, seven padding pixels around the top-left 2x2
    assert st[2][1] == 2  # (0, 1) and (1, 1)


# ---- real maps: the furniture effect (Bormann et al. 2016 report lower scores on furnished maps) ----
REAL_MAPS = ("lab_ipa", "lab_c_scan", "lab_b_scan", "office_d")


@pytest.fixture(scope="module")
def real_scores(ipa_maps_dir):
    from roomseg_jax.baselines._maps import free_mask, read_gray
    from roomseg_jax.metrics import ipa_gt_labels
    out = {}
    for m in REAL_MAPS:
        gt = ipa_gt_labels(read_gray(ipa_maps_dir / f"{m}_gt_segmentation.png"))
        for variant, name in (("plain", f"{m}.png"), ("furnished", f"{m}_furnitures.png")):
            free = free_mask(read_gray(ipa_maps_dir / name))
            for method in SEGMENTER_NAMES:
                out[m, variant, method] = segmentation_scores(get_segmenter(method)(free, RES_M), gt)
    return out


def _mean(scores, variant, method, key):
    return float(np.mean([scores[m, variant, method][key] for m in REAL_MAPS]))


@pytest.mark.data
@pytest.mark.slow
@pytest.mark.parametrize("method", SEGMENTER_NAMES)
def test_furniture_lowers_recall_and_f_score(method, real_scores):
    """Furniture cuts rooms into pieces: recall drops for every method, and the F-score with it.

    Precision does not always drop (Bormann et al. report lower scores on furnished maps): the extra
    pieces are small and lie inside one room, so they count as precise segments. On all 13 maps
    (results/table1_offline.md) the per-room precision moves by +1.3 / +0.5 / -0.1 points, the
    area-weighted one by -2.5 / -4.3 / -0.6.
    """
    r_plain, r_furn = _mean(real_scores, "plain", method, "recall"), _mean(real_scores, "furnished", method, "recall")
    assert r_furn < r_plain - 0.03, (r_plain, r_furn)
    f = {v: 2 * _mean(real_scores, v, method, "precision") * _mean(real_scores, v, method, "recall")
         / (_mean(real_scores, v, method, "precision") + _mean(real_scores, v, method, "recall"))
         for v in ("plain", "furnished")}
    assert f["furnished"] < f["plain"], f


@pytest.mark.data
@pytest.mark.slow
@pytest.mark.parametrize("method", SEGMENTER_NAMES)
def test_plain_real_maps_are_segmented_well(method, real_scores):
    assert _mean(real_scores, "plain", method, "precision") > 0.8
    assert _mean(real_scores, "plain", method, "recall") > 0.85
