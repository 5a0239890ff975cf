"""Room colours (``viz``): a colouring of the room adjacency graph, so that neighbours never share a
colour, the same labels always give the same picture, and every room picture uses it."""

import itertools

import cv2
import numpy as np
import pytest

from roomseg_jax import viz

MIN_DELTA_E = 20.0   # CIELAB distance below which two flat areas read as "the same colour"


def _lab(bgr) -> np.ndarray:
    lab = cv2.cvtColor(np.asarray(bgr, np.uint8).reshape(1, -1, 3), cv2.COLOR_BGR2LAB)[0].astype(float)
    return lab * [100 / 255, 1, 1] - [0, 128, 128]


def _delta_e(a, b) -> float:
    return float(np.linalg.norm(_lab([a])[0] - _lab([b])[0]))


def _old_palette(n: int) -> np.ndarray:
    """The colours viz used before: golden-angle hues per room id (neighbour-blind)."""
    hues = (np.arange(n) * 137.508) % 180
    hsv = np.stack([hues, np.full(n, 150), np.full(n, 230)], -1).astype(np.uint8)[None]
    return np.concatenate([np.zeros((1, 3), np.uint8), cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0]])


def _worst_neighbours(labels, table) -> float:
    """The least CIELAB distance between the colours of two adjacent rooms."""
    return min(_delta_e(table[i], table[j]) for i, j in viz.room_adjacency(labels))


@pytest.fixture(scope="module")
def many_rooms():
    """A Voronoi partition of a 120 x 160 grid into 60 rooms (ids 1..60 in random order), with one-cell
    walls (0) on some of the boundaries: many rooms touch, directly or across a wall."""
    rng = np.random.default_rng(7)
    h, w, n = 120, 160, 60
    seeds = rng.uniform([0, 0], [h, w], (n, 2))
    rr, cc = np.mgrid[0:h, 0:w]
    d = (rr[..., None] - seeds[:, 0]) ** 2 + (cc[..., None] - seeds[:, 1]) ** 2
    lab = (rng.permutation(n) + 1)[np.argmin(d, -1)].astype(np.int32)
    edge = np.zeros((h, w), bool)
    edge[1:] |= lab[1:] != lab[:-1]
    lab[edge & (rr % 3 == 0)] = 0
    return lab


def test_adjacent_rooms_never_share_a_colour(many_rooms):
    lab = many_rooms
    pairs = viz.room_adjacency(lab)
    assert len(pairs) > 100
    colouring = viz.room_colouring(lab)
    assert set(colouring) == set(np.unique(lab[lab > 0]).tolist())
    assert all(colouring[i] != colouring[j] for i, j in pairs)
    assert max(colouring.values()) < len(viz.PALETTE)  # a planar map needs few colours
    assert _worst_neighbours(lab, viz.colour_table(lab)) >= MIN_DELTA_E


def test_palette_is_well_separated():
    d = [_delta_e(a, b) for a, b in itertools.combinations(viz.PALETTE, 2)]
    assert len(viz.PALETTE) >= 10 and min(d) >= 30.0
    for c in viz.PALETTE:  # not a grey of the map, nor black / white
        assert min(_delta_e(c, g) for g in ((0, 0, 0), viz.FREE_BGR, viz.OBSTACLE_BGR, viz.UNKNOWN_BGR)) >= 25


def test_old_palette_fails_where_the_colouring_holds():
    """Rooms 1, 5 and 18 side by side (hues 0, 10 and 177.6 of 180 under the golden angle: all reds)."""
    lab = np.zeros((30, 90), np.int32)
    lab[:, 0:30], lab[:, 30:60], lab[:, 60:90] = 5, 1, 18
    lab[:5, :5] = 2   # a few other rooms so that the ids are not the only ones
    assert viz.room_adjacency(lab) == [(1, 5), (1, 18), (2, 5)]
    assert _worst_neighbours(lab, _old_palette(18)) < MIN_DELTA_E            # the old picture: two reds
    assert _worst_neighbours(lab, viz.colour_table(lab)) >= MIN_DELTA_E


def test_same_labels_same_picture_and_relabelling_free(many_rooms):
    lab = many_rooms
    a = viz.colour_labels(lab)
    np.testing.assert_array_equal(a, viz.colour_labels(lab.copy()))
    assert a.dtype == np.uint8 and a.shape == lab.shape + (3,)
    assert ((a.sum(-1) > 0) == (lab > 0)).all()   # black exactly where there is no room


def test_touching_within_reach():
    lab = np.zeros((10, 30), np.int32)
    lab[:, :10], lab[:, 16:] = 1, 2           # a 6-cell gap
    assert viz.room_adjacency(lab, reach=3) == [(1, 2)] == viz.room_adjacency(lab)
    assert viz.room_adjacency(lab, reach=2) == []
    assert viz.room_colouring(lab, reach=2, extra_edges=[(1, 2)]) in ({1: 0, 2: 1}, {1: 1, 2: 0})


def test_kept_colours_stay_while_neighbours_differ():
    lab = np.zeros((10, 40), np.int32)
    lab[:, :10], lab[:, 10:20] = 1, 2
    first = viz.room_colouring(lab, keep={})
    lab[:, 20:30] = 3                         # a new room beside 2
    second = viz.room_colouring(lab, keep=first)
    assert second[1] == first[1] and second[2] == first[2] and second[3] != second[2]
    clash = viz.room_colouring(lab, keep={1: 0, 2: 0, 3: 0})
    assert clash[1] != clash[2] != clash[3]


def test_overlay_and_offline_labels_use_the_colouring(many_rooms):
    from roomseg_jax.baselines._maps import label_colours
    lab = many_rooms
    free = lab > 0
    img = viz.overlay(lab, free, ~free, scale=1)
    table = viz.colour_table(lab)
    np.testing.assert_array_equal(img[lab > 0], table[lab[lab > 0]])
    np.testing.assert_array_equal(label_colours(lab), viz.colour_labels(lab))


def test_colours_beyond_the_palette_stay_distinct():
    cols = [tuple(viz.colour(i)) for i in range(40)]
    assert len(set(cols)) == 40


def test_overlay_draws_passages_apart_from_doors():
    """A passage (no door frame) is drawn magenta, a door red: the picture tells them apart."""
    from roomseg_jax.explore.rooms.topology import TopologyMap
    from roomseg_jax.explore.types import Door
    labels = np.zeros((60, 90), np.int32)
    labels[5:55, 5:40], labels[5:55, 45:85] = 1, 2
    topo = TopologyMap(np.array([30.5, 20.5]))
    wp = np.array([[30.5, 38.5], [30.5, 48.5]])
    topo.connect(Door(np.array([10.0, 42.5]), np.array([25.0, 42.5]), wp, kind="passage"), 0, 0,
                 topo.add_node(np.array([30.5, 60.5]), "explored"))
    topo.connect(Door(np.array([35.0, 42.5]), np.array([50.0, 42.5]), wp + [10, 0]), 0, 0,
                 topo.add_node(np.array([40.5, 60.5]), "explored"))
    img = viz.overlay(labels, labels > 0, labels == 0, topo, scale=2)
    colours = {tuple(int(x) for x in c) for c in img.reshape(-1, 3)}
    assert viz.PASSAGE_BGR in colours and viz.DOOR_BGR in colours
    assert tuple(img[2 * 17, 2 * 42 + 1]) == viz.PASSAGE_BGR and tuple(img[2 * 42, 2 * 42 + 1]) == viz.DOOR_BGR
