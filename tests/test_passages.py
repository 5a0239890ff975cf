"""Passages: rooms without a door between them are cut where free space narrows between two walls
(issue 14), and nowhere else: not across a corridor, not in an L, not at furniture."""

import numpy as np
import pytest
from helpers import OPEN_PLAN, rooms

from roomseg_jax.explore.rooms import narrowness as nw
from roomseg_jax.explore.rooms import passages as ps
from roomseg_jax.explore.rooms import split as room_split
from roomseg_jax.explore.rooms.topology import EXPLORED, TopologyMap


L_ROOM = rooms((10, 130, 10, 70), (70, 130, 10, 200))                           # an L, 3 m arms
T_JUNCTION = rooms((60, 90, 10, 250), (60, 135, 115, 145))                      # 1.5 m corridors meeting
ROOM_ON_CORRIDOR = rooms((10, 40, 10, 250), (40, 130, 60, 160))                 # a 5 m open front on a corridor


def n_parts(free):
    labels, cuts = ps.split_region(free)
    return len(np.unique(labels[labels > 0])), cuts


def test_an_open_plan_pair_is_split_at_its_opening():
    n, cuts = n_parts(OPEN_PLAN)
    assert n == 2 and len(cuts) == 1
    assert 1.5 <= cuts[0].width_m <= 2.3   # the opening (2 m), not a cut through a room
    assert all(108 <= c <= 120 for c in (cuts[0].p[1], cuts[0].q[1]))


def test_a_partition_with_a_wide_gap_is_cut_along_its_line():
    """Open plan: a 4 m partition between two rooms, 3 m of it open. The free space hardly narrows
    (the opening is most of the wall, 0.75 x the rooms' inscribed diameter), but the two stubs on
    one line mark the boundary."""
    pair = rooms((10, 90, 10, 210))
    pair[10:20, 108:111] = False    # the partition's stubs (0.5 m each), 3 cells thick
    pair[80:90, 108:111] = False
    labels, cuts = ps.split_region(pair)
    assert len(np.unique(labels[labels > 0])) == 2 and len(cuts) == 1
    assert 2.8 <= cuts[0].width_m <= 3.2 and all(108 <= e[1] <= 111 for e in (cuts[0].p, cuts[0].q))
    assert len(np.unique(ps.split_region(pair, ps.PassageParams(wall_gaps=False))[0])) == 2   # 0 and one room


def test_a_wide_gap_between_short_wall_ends_is_cut_along_its_line():
    """The same partition with 15 cm stubs (3 cells, the shortest wall end the generator leaves
    beside an open-plan opening): still a boundary, not a narrowing."""
    pair = rooms((10, 80, 10, 210))
    pair[10:13, 108:111] = False    # 15 cm stubs, 3 cells thick: a 3.2 m gap
    pair[77:80, 108:111] = False
    labels, cuts = ps.split_region(pair)
    assert len(np.unique(labels[labels > 0])) == 2 and len(cuts) == 1
    assert all(108 <= e[1] <= 111 for e in (cuts[0].p, cuts[0].q))
    assert len(np.unique(ps.split_region(pair, ps.PassageParams(wall_gaps=False))[0])) == 2   # 0 and one room


def open_bays():
    """lab_a_scan's open cubicles: a 2 m corridor (rows 10-50) over four 3 m x 2 m bays (rows 50-90)
    whose 20 cm partitions end at the corridor, three of them with a 75 cm hook along the front."""
    free = rooms((10, 90, 10, 252), shape=(100, 262))
    for c in (70, 130, 190):
        free[50:90, c:c + 4] = False
    for c in (130, 190, 252):
        free[50:53, c - 15:c] = False
    return free


def test_open_bays_are_cut_between_a_partition_tip_and_a_hook():
    """Each bay's front runs from a partition's tip (a wall across the front line that ends there,
    for bays 3 and 4 with the neighbour's hook at the tip) to a hook (a stub on the line); the free
    space does not narrow enough for a clearance cut (2.05 m against 2 m deep bays), so only the
    tips make them wall ends."""
    corridor = (slice(20, 45), slice(20, 240))
    bays = [(slice(60, 88), slice(c + 6, c + 56)) for c in (70, 130, 190)]   # bays 2, 3 and 4
    labels, cuts = ps.split_region(open_bays())
    for bay in bays:
        assert len(np.unique(labels[bay])) == 1
        assert not set(np.unique(labels[bay])) & set(np.unique(labels[corridor]))
    assert sum(abs(c.p[0] - 50.5) <= 1 and abs(c.q[0] - 50.5) <= 1 for c in cuts) == 3   # along the fronts
    labels, _ = ps.split_region(open_bays(), ps.PassageParams(wall_tips=False))
    assert all(set(np.unique(labels[bay])) & set(np.unique(labels[corridor])) for bay in bays)


def test_facing_door_jambs_do_not_cut_a_corridor():
    """Two doors facing each other across a 1.5 m corridor: each jamb is a wall's tip, and a line
    between two tips would cross the corridor; only the doorways themselves are cut."""
    free = rooms((10, 47, 10, 250), (50, 80, 10, 250), (83, 130, 10, 250))
    free[47:50, 100:118] = True
    free[80:83, 100:118] = True
    labels, cuts = ps.split_region(free)
    assert len(np.unique(labels[labels > 0])) == 3 and len(np.unique(labels[55:75, 20:240])) == 1
    assert all(abs(c.p[0] - c.q[0]) <= 1 for c in cuts)   # along the walls, none across the corridor


def test_an_l_shaped_room_is_not_split():
    assert n_parts(L_ROOM)[0] == 1


def test_a_corridor_t_junction_is_not_cut():
    assert n_parts(T_JUNCTION)[0] == 1


def test_a_room_opening_on_a_corridor_is_cut_only_where_it_narrows():
    """A room whose whole 5 m front opens on a corridor (wider than any passage) is not cut along the
    front and not in itself; a cut, if any, goes straight across a corridor arm away from the room.
    The same room behind a 1.5 m opening is cut there."""
    labels, cuts = ps.split_region(ROOM_ON_CORRIDOR)
    assert len(np.unique(labels[40:130, 60:160])) == 1
    assert all(abs(c.p[1] - c.q[1]) <= 3 and (c.p[1] <= 63 or c.p[1] >= 157) for c in cuts)   # at its edges
    narrow = rooms((10, 40, 10, 250), (46, 136, 60, 160), (38, 48, 100, 130))
    n, cuts = n_parts(narrow)
    assert n == 2 and len(cuts) == 1 and 40 <= cuts[0].p[0] <= 48


def test_passage_candidates_need_walls_on_both_ends():
    """A narrowing of the free space against unknown space is not a passage: ``candidates`` pairs
    wall cells only, so a cut cannot end in the open."""
    for ratio, pas in ps.candidates(OPEN_PLAN):
        for end in (pas.p, pas.q):
            r, c = int(end[0]), int(end[1])
            assert not OPEN_PLAN[r, c]


def _explored_room_pair(furniture=None):
    """A topology map with one explored room over the open-plan pair, as an episode leaves it."""
    from roomseg_jax.explore.rooms.final import final_labels
    free = OPEN_PLAN.copy()
    wall = ~OPEN_PLAN
    if furniture is not None:
        free = free & ~furniture
    topo = TopologyMap(np.array([60.5, 60.5]))
    topo.set_explored(0)
    explored = np.ones_like(free)
    labels = final_labels(topo, free, wall, explored, 3)
    return topo, labels, free, wall, explored


def test_split_rooms_adds_a_passage_edge_and_a_node():
    from roomseg_jax.explore.rooms.final import final_labels
    topo, labels, free, wall, explored = _explored_room_pair()
    assert len(np.unique(labels[labels > 0])) == 1          # doors only: the pair is one room
    added = room_split.split_rooms(topo, labels, explored & ~wall, free)
    assert len(added) == 1 and added[0].kind == "passage" and topo.graph.number_of_nodes() == 2
    assert topo.status(1) == EXPLORED
    labels = final_labels(topo, free, wall, explored, 3)
    assert len(np.unique(labels[labels > 0])) == 2
    assert labels[60, 60] != labels[60, 160]
    edge = next(iter(topo.to_json(lambda rc: [float(rc[1]), float(rc[0])])["links"]))
    assert edge["kind"] == "passage"


def test_furniture_narrowing_a_room_cuts_nothing():
    """A sofa across the middle of one room narrows the agent's free map, not its wall-only map."""
    one_room = rooms((10, 110, 10, 210))
    sofa = np.zeros_like(one_room)
    sofa[10:45, 105:115] = True
    sofa[75:110, 105:115] = True
    from roomseg_jax.explore.rooms.final import final_labels
    topo = TopologyMap(np.array([60.5, 40.5]))
    free, wall, explored = one_room & ~sofa, ~one_room, np.ones_like(one_room)
    labels = final_labels(topo, free, wall, explored, 3)
    assert room_split.split_rooms(topo, labels, explored & ~wall, free) == []
    assert ps.split_region(one_room & ~sofa)[1]   # the rule itself would cut at the sofa: the map decides


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="passage widths"):
        ps.PassageParams(min_passage_width_m=2.0, max_passage_width_m=1.0)
    with pytest.raises(ValueError, match="resolution"):
        ps.segment(OPEN_PLAN, 0.1)


def test_near_rooms_on_the_rooms_box_equal_the_whole_map():
    """``near_rooms`` (furniture cells to the nearest room, on the rooms' box) equals the whole-map
    transform bit for bit on fresh random rooms in a larger map, equidistant ties included (rooms of
    different labels side by side); no room: the labels unchanged."""
    from scipy import ndimage

    from roomseg_jax.explore.rooms.split import near_rooms
    rng = np.random.default_rng()
    for _ in range(3):
        labels = np.zeros((160, 200), np.int32)
        r0, c0 = rng.integers(50, 90), rng.integers(50, 110)
        for k in range(1, 5):   # four rooms in a row, gaps of unlabelled open cells between them
            labels[r0:r0 + 30, c0 + 22 * (k - 1):c0 + 22 * (k - 1) + 18] = k
        labels[rng.random(labels.shape) < 0.2] = 0
        open_ = rng.random(labels.shape) < 0.8
        dist, (ri, ci) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        want = np.where(open_ & (labels == 0) & (dist <= 10), labels[ri, ci], labels)
        got = near_rooms(labels, open_, reach=10)
        np.testing.assert_array_equal(got, want)
        assert (got != labels).sum() > 100
    empty = np.zeros((20, 20), np.int32)
    assert near_rooms(empty, np.ones((20, 20), bool)) is empty


def _final_labels_whole_map(topo, free, wall, explored, thickness, fill="free", fill_radius=20, grow_cells=1):
    """``final.final_labels`` as it was, every transform on the whole map (the reference)."""
    from scipy import ndimage
    walls = topo.door_walls(free.shape, thickness)
    parts, _ = ndimage.label(free & ~walls, structure=np.ones((3, 3), bool))
    labels = np.zeros(free.shape, np.int32)
    next_id = 1
    for node in sorted(topo.graph.nodes):
        ids = {int(parts[int(a[0]), int(a[1])]) for a in topo.anchors(node)}
        ids.discard(0)
        ids = [i for i in ids if not (labels[parts == i] > 0).any()]
        if ids:
            labels[np.isin(parts, ids)] = next_id
            next_id += 1
    target = walls & free
    if fill == "rooms":
        holes = ndimage.binary_fill_holes(labels > 0) & (labels == 0)
        parts_h, n = ndimage.label(holes, structure=np.ones((3, 3), bool))
        for k in range(1, n + 1):   # a hole that meets a wall is a wall block, not furniture
            if (ndimage.binary_dilation(parts_h == k, structure=np.ones((3, 3), bool)) & wall).any():
                holes[parts_h == k] = False
        target = target | (explored & ~wall & ~free) | holes
    if labels.any():
        dist, (ri, ci) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        take = ((target & (dist <= fill_radius)) | (explored & ~free & (dist <= grow_cells))) & (labels == 0)
        labels[take] = labels[ri[take], ci[take]]
    return labels


def test_final_labels_on_the_rooms_box_equal_the_whole_map():
    """``final_labels`` (its transforms on the rooms' box) equals the whole-map reference bit for bit
    on fresh random rooms with furniture holes inside a larger map, both fill rules; rooms touching
    the map's edge too."""
    from roomseg_jax.explore.rooms.final import final_labels
    rng = np.random.default_rng()
    for trial in range(4):
        h, w = 150, 190
        wall = np.ones((h, w), bool)
        r0, c0 = (0, 0) if trial == 3 else (rng.integers(30, 60), rng.integers(30, 70))
        for k in range(3):   # three rooms side by side, walls between them
            wall[r0 + 2:r0 + 50, c0 + 2 + 40 * k:c0 + 38 + 40 * k] = False
            wall[r0 + 20:r0 + 26, c0 + 38 + 40 * k:c0 + 42 + 40 * k] = False     # an opening to the next
        furniture = rng.random((h, w)) < 0.15
        furniture[r0 + 9:r0 + 12, c0 + 9:c0 + 12] = False    # the seeds stand on free cells: each room is claimed
        furniture[r0 + 29:r0 + 32, c0 + 89:c0 + 92] = False
        furniture[r0 + 10:r0 + 40, c0 + 122:c0 + 135] = True   # seen, unwalled, off every room: near ones join
        wall[r0 + 10:r0 + 40, c0 + 122:c0 + 135] = False
        wall[r0 + 36:r0 + 46, c0 + 20:c0 + 30] = True    # a free-standing wall block in the first room
        free = ~wall & ~furniture
        explored = ~wall | (rng.random((h, w)) < 0.3)
        topo = TopologyMap(np.array([r0 + 10.5, c0 + 10.5]))
        topo.add_node(np.array([r0 + 30.5, c0 + 90.5]), EXPLORED)
        for fill in ("free", "rooms"):
            want = _final_labels_whole_map(topo, free, wall, explored, 3, fill)
            got = final_labels(topo, free, wall, explored, 3, fill)
            np.testing.assert_array_equal(got, want)
            assert (got > 0).sum() > 1000


def test_a_wall_block_standing_in_the_rooms_is_no_room_a_furniture_hole_is():
    """``fill="rooms"``: the unseen inside of a free-standing wall block (an office's inner ring of
    walls, a pillar: hatched or gray in a plan) stays unlabelled; the unseen inside of a table, which
    meets no wall, takes the room's label."""
    from roomseg_jax.explore.rooms.final import final_labels
    wall = np.ones((80, 120), bool)
    wall[5:75, 5:115] = False
    wall[30:50, 40:80] = True                        # the block: walls 2 cells thick, an unseen inside
    explored = ~wall
    explored[30:50, 40:80] = False
    explored[30:32, 40:80] = explored[48:50, 40:80] = True
    explored[30:50, 40:42] = explored[30:50, 78:80] = True
    table = np.zeros_like(wall)
    table[10:20, 90:105] = True                      # seen only at its rim: an unseen inside
    explored[11:19, 91:104] = False
    free = ~wall & ~table
    topo = TopologyMap(np.array([20.5, 20.5]))
    labels = final_labels(topo, free, wall, explored, 3, "rooms")
    assert (labels[34:46, 44:76] == 0).all()        # the block's inside
    assert (labels[10:20, 90:105] == labels[20, 20]).all() and labels[20, 20] > 0


def test_window_primitives_equal_the_whole_map():
    """``split_region`` tests each candidate on its line's window: ``draw_segment`` with an
    ``origin`` marks the whole-map cells that fall in the window, and ``_dilated_in`` equals the
    whole-map dilation there, on fresh random segments and masks (map edges included)."""
    from roomseg_jax.morphology import draw_segment
    from roomseg_jax.morphology import dilate_square
    rng = np.random.default_rng()
    shape = (90, 120)
    for _ in range(40):
        a, b = rng.uniform(-3, [93, 123], 2), rng.uniform(-3, [93, 123], 2)
        pas = ps.Passage(a, b, float(np.hypot(*(b - a))) * 0.05)
        full = np.zeros(shape, bool)
        draw_segment(full, a, b, 3)
        win = ps._window(shape, pas, 5)
        part = np.zeros((win[0].stop - win[0].start, win[1].stop - win[1].start), bool)
        draw_segment(part, a, b, 3, origin=(win[0].start, win[1].start))
        np.testing.assert_array_equal(part, full[win])
        assert part.sum() == full.sum()   # the window holds the whole line
        mask = rng.random(shape) < 0.02
        np.testing.assert_array_equal(ps._dilated_in(mask, win, 3), dilate_square(mask, 3)[win])


def _beside_whole_array(shape, a, b, thickness):
    """The old ``narrowness.beside``: the same formula over every cell of the array."""
    rr, cc = np.mgrid[:shape[0], :shape[1]]
    x = np.stack([rr + 0.5, cc + 0.5], -1) - a
    v = b - a
    t = (x @ v) / max(v @ v, 1e-9)
    d = np.hypot(*np.moveaxis(x - t[..., None] * v, -1, 0))
    return (t > 0.05) & (t < 0.95) & (d <= thickness / 2 + 2)


def test_beside_on_the_segments_box_equals_the_whole_array():
    """``narrowness.beside`` computes on the segment's box: the same cells as the formula over the whole array,
    on fresh random segments (ends off the array and degenerate ones included)."""
    rng = np.random.default_rng()
    for _ in range(60):
        shape = tuple(rng.integers(20, 90, 2))
        a = rng.uniform(-4, np.array(shape) + 4)
        b = a if rng.random() < 0.1 else rng.uniform(-4, np.array(shape) + 4)
        t = int(rng.integers(1, 5))
        np.testing.assert_array_equal(nw.beside(shape, a, b, t), _beside_whole_array(shape, a, b, t))


def test_a_memo_kept_across_a_growing_region_gives_the_same_split(monkeypatch):
    """The online split keeps one memo per episode while a room's region grows: ``split_region`` with
    it gives the same parts and cuts as without, on fresh random rooms seen in three growing parts;
    it never measures more candidate windows than without, and a try on a region it has seen
    measures none."""
    calls = {"n": 0}
    radii_in = nw.radii_in

    def counted(*args):
        calls["n"] += 1
        return radii_in(*args)
    monkeypatch.setattr(nw, "radii_in", counted)
    rng = np.random.default_rng()
    measured = 0
    for _ in range(3):
        room = np.ones((90, 140), bool)
        room[[0, -1]], room[:, [0, -1]] = False, False
        for _ in range(5):
            r, c = rng.integers(2, 80), rng.integers(2, 130)
            room[r:r + rng.integers(2, 5), c:c + rng.integers(15, 60)] = False
            room[r:r + rng.integers(15, 60), c:c + rng.integers(2, 5)] = False
        memo = {}
        for frac in (0.5, 0.75, 1.0):
            part = room.copy()
            part[:, int(frac * room.shape[1]):] = False
            calls["n"] = 0
            got = ps.split_region(part, memo=memo)
            with_memo = calls["n"]
            calls["n"] = 0
            want = ps.split_region(part)
            np.testing.assert_array_equal(got[0], want[0])
            assert [(c.p.tolist(), c.q.tolist(), c.width_m) for c in got[1]] == \
                [(c.p.tolist(), c.q.tolist(), c.width_m) for c in want[1]]
            assert with_memo <= calls["n"]
            measured += calls["n"]
        calls["n"] = 0
        again = ps.split_region(room, memo=memo)
        assert calls["n"] == 0
        np.testing.assert_array_equal(again[0], want[0])
    assert measured > 0   # the rooms had candidates to measure


def test_a_node_that_claims_no_cell_does_not_join_the_parts_of_a_cut_room():
    """Three rooms in a row behind 1 m openings, all one door-bounded room of node 0 (seeded in
    the last). Node 1 claims no cell: its seed and entry lie in node 0's room (a door between them
    separated nothing). Cut at both openings, the room is three rooms; node 1's anchors, in the
    first two, must not claim both of them as one room (``merge_claimless``)."""
    from roomseg_jax.explore.rooms.final import final_labels
    from roomseg_jax.explore.types import Door
    free = rooms((10, 70, 10, 70), (10, 70, 81, 139), (10, 70, 150, 210), (30, 50, 69, 82), (30, 50, 138, 151))
    wall, explored = ~free, np.ones_like(free)
    topo = TopologyMap(np.array([40.5, 180.5]))
    topo.set_explored(0)
    ghost = topo.add_node(np.array([40.5, 40.5]), EXPLORED)
    door = Door(np.array([15.0, 100.0]), np.array([15.0, 103.0]), np.array([[20.5, 180.5], [40.5, 110.5]]),
                width_m=0.15, score=1.0)
    topo.connect(door, 0, 0, ghost)   # ghost's entry waypoint in the middle room
    labels = final_labels(topo, free, wall, explored, 3)
    assert len(np.unique(labels[labels > 0])) == 1 and "label" not in topo.graph.nodes[ghost]
    assert len(room_split.split_rooms(topo, labels, explored & ~wall, free)) == 2
    labels = final_labels(topo, free, wall, explored, 3)
    assert len({labels[40, 40], labels[40, 110], labels[40, 180]} - {0}) == 3


def _wall_gaps_by_column(free, params=ps.PassageParams()):
    """``passages.wall_gaps`` as it was, one column at a time (the reference; the grouping of the
    found runs into cuts, ``_gap_cuts``, is shared: this change left it as it was)."""
    from roomseg_jax.explore.rooms.passages import _gap_cuts, _partition_tip
    from roomseg_jax.sim.scene import CELL_M
    lo, hi = params.min_passage_width_m / CELL_M, params.max_passage_width_m / CELL_M
    stub, side = params.stub_cells, params.stub_side_cells
    out = []
    for flip in (False, True):
        f = free.T if flip else free
        n_rows, n_cols = f.shape

        def stub_end(rows, c):
            if rows.start < 0 or rows.stop > n_rows or f[rows, c].any():
                return False
            left, right = f[rows, c - side:c], f[rows, c + 1:c + 1 + side]
            return bool(left.any(1).all() and right.any(1).all())

        found = []
        for c in range(side, n_cols - side):
            wall = ~f[:, c]
            d = np.diff(np.concatenate([[1], wall.astype(np.int8), [1]]))
            for a, b in zip(np.flatnonzero(d == -1), np.flatnonzero(d == 1)):
                if not lo <= b - a <= hi or a < 1 or b >= n_rows:
                    continue
                top, bottom = stub_end(slice(a - stub, a), c), stub_end(slice(b, b + stub), c)
                if (top and bottom) or (params.wall_tips and (
                        (top and _partition_tip(f, b, c, side)) or (bottom and _partition_tip(f, a - 1, c, side)))):
                    found.append((c, a, b))
        out += _gap_cuts(found, flip)
    return out


def test_wall_gaps_equal_the_column_by_column_reference():
    """``wall_gaps`` (every column's runs and stubs at once) gives the same cuts in the same order as
    the column-by-column reference, on fresh random rooms with partitions, stubs, tips and clutter
    (map edges included) and with both tip settings."""
    rng = np.random.default_rng()
    n_cuts = 0
    for trial in range(30):
        h, w = rng.integers(40, 120), rng.integers(40, 160)
        free = np.zeros((h, w), bool)
        free[rng.integers(0, 3):h - rng.integers(0, 3), rng.integers(0, 3):w - rng.integers(0, 3)] = True
        for _ in range(rng.integers(2, 8)):   # partitions and stubs, thin or thick, both directions
            r, c, n, t = rng.integers(0, h), rng.integers(0, w), rng.integers(3, 60), rng.integers(1, 4)
            if rng.random() < 0.5:
                free[r:r + n, c:c + t] = False
            else:
                free[r:r + t, c:c + n] = False
        for _ in range(rng.integers(1, 4)):   # wall lines across the room with gaps in them
            t = rng.integers(1, 4)
            line = np.zeros((h, w), bool)
            if rng.random() < 0.5:
                c = rng.integers(0, w - t)
                line[:, c:c + t] = True
                for _ in range(rng.integers(1, 4)):
                    r = rng.integers(0, h)
                    line[r:r + rng.integers(8, 75), :] = False
            else:
                r = rng.integers(0, h - t)
                line[r:r + t, :] = True
                for _ in range(rng.integers(1, 4)):
                    c = rng.integers(0, w)
                    line[:, c:c + rng.integers(8, 75)] = False
            free &= ~line
        free &= rng.random((h, w)) > 0.01 * (trial % 3)
        for tips in (True, False):
            params = ps.PassageParams(wall_tips=tips)
            got, want = ps.wall_gaps(free, params), _wall_gaps_by_column(free, params)
            assert [(g.p.tolist(), g.q.tolist(), g.width_m) for g in got] == \
                [(g.p.tolist(), g.q.tolist(), g.width_m) for g in want]
            n_cuts += len(want)
    assert n_cuts > 10
