"""Procedural scenes: invariants over many seeds (reachability, doors on walls, GT cover, seeding)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.sim.generator import ROBOT_RADIUS_CELLS, generate
from roomseg_jax.sim.scene import CELL_M, SurfaceKind, passable, validate_scene

SEEDS = range(12)


@pytest.fixture(scope="module")
def scenes():
    return [generate(s, kind, clutter) for s in SEEDS
            for kind, clutter in (("apartment", 0.8), ("office", 0.3))]


def _robot_components(scene):
    free = np.asarray(passable(scene))
    clear = ndimage.distance_transform_edt(free) > ROBOT_RADIUS_CELLS
    labels, _ = ndimage.label(clear, structure=np.ones((3, 3)))
    return labels


def test_sizes_and_room_counts(scenes):
    for s in scenes:
        area = np.prod(s.shape) * CELL_M ** 2
        assert 35 <= area <= 270, area
        assert 3 <= s.room.max() <= 13
        assert 2.5 <= float(s.ceiling_m) <= 2.8


def test_every_room_reachable_by_the_robot(scenes):
    for s in scenes:
        labels = _robot_components(s)
        room = np.asarray(s.room)
        main = np.bincount(labels[labels > 0]).argmax()
        for r in range(1, room.max() + 1):
            assert (labels[room == r] == main).any(), f"room {r} unreachable"


def test_doors_on_walls_with_lintels(scenes):
    for s in scenes:
        kinds = np.asarray(s.surface_kind)
        for d, (r0, c0, r1, c1) in enumerate(np.asarray(s.doors)):
            width_m = np.hypot(r1 - r0, c1 - c0) * CELL_M
            assert 0.7 - 1e-6 <= width_m <= 1.2 + 1e-6
            mid = int((r0 + r1) / 2), int((c0 + c1) / 2)
            sid = int(s.surface[mid])
            assert s.surface_door[sid] == d
            if s.door_open[d]:
                assert kinds[sid] == SurfaceKind.DOOR_FRAME
                assert 2.0 <= s.bottom_m[mid] <= 2.1 and s.top_m[mid] == s.ceiling_m
                # the opening joins two different rooms
                normal = np.array([c1 - c0, -(r1 - r0)]) / np.hypot(r1 - r0, c1 - c0)
                sides = [np.asarray(s.room)[tuple((np.array(mid) + k * 6 * normal).astype(int))] for k in (-1, 1)]
                assert sides[0] > 0 and sides[1] > 0 and sides[0] != sides[1]
            else:
                assert kinds[sid] == SurfaceKind.DOOR_CLOSED and s.bottom_m[mid] == 0
            # the jambs on both ends are walls
            assert s.top_m[int(r0), int(c0)] == s.ceiling_m or s.top_m[int(r0 - (r1 > r0)), int(c0 - (c1 > c0))] > 0


def test_ground_truth_covers_every_free_cell(scenes):
    for s in scenes:
        validate_scene(s)
        free = np.asarray(passable(s))
        assert ((np.asarray(s.room) > 0) == free).all()


def test_clutter_knob_and_hard_negatives(scenes):
    dense = [s for s in scenes[::2]]
    fractions = []
    kinds_seen = set()
    for s in dense:
        kinds = np.asarray(s.surface_kind)[np.asarray(s.surface)]
        furn = (kinds == SurfaceKind.FURNITURE) | ((kinds == SurfaceKind.DISTRACTOR) & (np.asarray(s.top_m) < s.ceiling_m))
        room = np.asarray(s.room)
        for r in range(1, room.max() + 1):
            area = ndimage.binary_dilation(room == r, iterations=40) & (furn | (room == r))
            fractions.append(furn[area].mean())
        kinds_seen |= set(np.unique(kinds).tolist())
        assert (~np.asarray(s.door_open)).any(), "closed doors exist"
    assert max(fractions) >= 0.25
    assert SurfaceKind.DISTRACTOR in kinds_seen
    sparse = generate(0, "apartment", 0.0)
    kinds = np.asarray(sparse.surface_kind)[np.asarray(sparse.surface)]
    assert not (kinds == SurfaceKind.FURNITURE).any()


def test_open_plan_openings_exist():
    """Some rooms meet with no door: neighbouring cells of two rooms, both open to the ceiling."""
    found = 0
    for seed in range(12):
        s = generate(seed, "apartment", 0.2)
        room = np.where(np.asarray(s.top_m) == 0, np.asarray(s.room), 0)   # lintel cells excluded
        a, b = room[:, :-1], room[:, 1:]
        c, d = room[:-1, :], room[1:, :]
        found += bool(((a != b) & (a > 0) & (b > 0)).any() or ((c != d) & (c > 0) & (d > 0)).any())
    assert found >= 2


def test_same_seed_identical_arrays():
    a, b = generate(7, "office", 0.5), generate(7, "office", 0.5)
    for k in a.keys():
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))
    c = generate(8, "office", 0.5)
    assert a.top_m.shape != c.top_m.shape or not np.array_equal(a.top_m, c.top_m)


def test_bad_arguments():
    with pytest.raises(ValueError, match="kind"):
        generate(0, "castle")
    with pytest.raises(ValueError, match="clutter"):
        generate(0, "apartment", 1.5)
