"""Within-room exploration (Sec. III-B): DBSCAN clusters, geodesic cost, reachability, batched wavefront."""

import numpy as np
import pytest
from helpers import toy_kernels

from roomseg_jax.explore.policy import frontiers as fr


def strip(mask, r0, r1, c0, c1):
    mask[r0:r1, c0:c1] = True
    return mask


def test_dbscan_drops_noise_and_keeps_dense_groups():
    f = np.zeros((64, 64), bool)
    strip(f, 10, 12, 5, 25)      # 40 cells in a line: one cluster
    strip(f, 50, 52, 40, 60)     # another one, far away
    noise = np.array([[30, 10], [30, 30], [30, 50], [62, 10], [2, 50], [40, 5]])
    f[noise[:, 0], noise[:, 1]] = True  # isolated cells, > eps from everything: noise
    cl = fr.cluster_frontiers(f)
    assert len(cl) == 2
    assert sorted(c.size for c in cl) == [40, 40]
    for c in cl:
        assert np.all(f[c.cells[:, 0], c.cells[:, 1]])


def test_blacklisted_cells_are_ignored():
    f = strip(np.zeros((64, 64), bool), 10, 12, 5, 25)
    ignore = np.zeros_like(f)
    fr.blacklist_disk(ignore, np.array([11.0, 15.0]), 30)
    assert fr.cluster_frontiers(f, ignore=ignore) == []


def test_cost_uses_geodesic_distance_and_cluster_size():
    f = np.zeros((64, 64), bool)
    strip(f, 10, 12, 5, 25)   # near in a straight line, 40 cells
    strip(f, 40, 42, 5, 25)   # same size, geodesically far (behind a wall)
    cl = fr.cluster_frontiers(f)
    dist = np.full((64, 64), np.inf)
    dist[10:12, 5:25] = 50.0   # the near cluster is a long way round
    dist[40:42, 5:25] = 10.0
    goal, cost = fr.best_frontier(cl, dist)
    assert 40 <= goal[0] < 42
    assert cost == pytest.approx(10.0 - 2.0 * 40)
    # a much bigger cluster wins despite a longer path: w_size x size dominates
    strip(f, 10, 14, 5, 45)
    cl = fr.cluster_frontiers(f)
    dist[10:14, 5:45] = 50.0
    goal, _ = fr.best_frontier(cl, dist)
    assert goal[0] < 14


def test_unreachable_clusters_are_skipped():
    f = strip(np.zeros((64, 64), bool), 10, 12, 5, 25)
    cl = fr.cluster_frontiers(f)
    assert fr.best_frontier(cl, np.full((64, 64), np.inf)) is None
    dist = np.full((64, 64), np.inf)
    dist[10, 24] = 3.0  # only the cluster's end is reachable: that is the goal
    goal, _ = fr.best_frontier(cl, dist)
    np.testing.assert_allclose(goal, [10.5, 24.5])


def test_room_regions_stop_at_door_walls_and_batch():
    """Two rooms joined by a doorway; the door drawn as a wall keeps the wavefront in the start room."""
    h = w = 64
    free = np.zeros((h, w), bool)
    free[2:30, 2:62] = True
    free[34:62, 2:62] = True
    free[30:34, 28:36] = True   # doorway
    obstacle = ~free
    explored = free.copy()
    explored[34:62, 40:62] = False  # part of the lower room unknown
    walls = np.zeros((h, w), bool)
    walls[31:33, 26:38] = True
    k = toy_kernels()["wavefront"]
    seen_free = free & explored
    ins = [fr.wavefront_inputs(seen_free, obstacle, explored, wl, 1) for wl in (walls, np.zeros_like(walls))]
    fi, bl, un = (np.stack(x) for x in zip(*ins))
    seeds = np.array([[10, 10], [10, 10]], np.int32)
    region, frontier = fr.room_regions(fi, bl, un, seeds, k)
    assert region[0, 10, 10] and not region[0, 50, 10] and not frontier[0].any()
    assert region[1, 50, 10] and frontier[1].any()
    assert not (region & frontier).any()


def test_small_frontier_groups_are_goals_only_when_no_cluster_is_left():
    """A 10-cell frontier forms no DBSCAN cluster (min_samples 15) but is still a goal (no early room
    closure); a real cluster, when present, keeps the paper's choice; tiny scraps end the room."""
    f = strip(np.zeros((64, 64), bool), 30, 31, 40, 50)   # 10 cells in a row
    assert fr.cluster_frontiers(f) == []
    dist = np.full((64, 64), np.inf)
    dist[f] = 5.0
    groups = fr.leftover_groups(f, [])
    assert [g.size for g in groups] == [10]
    goal = fr.frontier_goal(f, dist)
    assert goal is not None and 30 <= goal[0] < 31 and 40 <= goal[1] < 50
    strip(f, 5, 7, 5, 25)       # a 40-cell cluster, geodesically farther than the small group
    dist[5:7, 5:25] = 60.0
    goal = fr.frontier_goal(f, dist)
    assert goal[0] < 7          # the cluster wins: leftovers are only a fallback
    scraps = np.zeros((64, 64), bool)
    scraps[[10, 40, 60], [10, 30, 50]] = True   # 1-cell groups, > eps apart
    assert fr.leftover_groups(scraps, []) == []
    assert fr.frontier_goal(scraps, np.zeros((64, 64))) is None


def test_leftover_groups_skip_clusters_blacklist_and_unreachable_cells():
    f = strip(np.zeros((64, 64), bool), 5, 7, 5, 25)       # cluster
    strip(f, 40, 41, 40, 52)                               # 12-cell group
    strip(f, 50, 51, 5, 17)                                # another, to be blacklisted
    strip(f, 60, 61, 30, 36)                               # 6 cells: below min_group_cells
    cl = fr.cluster_frontiers(f)
    ignore = np.zeros_like(f)
    fr.blacklist_disk(ignore, np.array([50.5, 11.0]), 7)
    groups = fr.leftover_groups(f, cl, ignore=ignore)
    assert [g.size for g in groups] == [12] and (groups[0].cells[:, 0] == 40).all()
    dist = np.full((64, 64), np.inf)
    assert fr.frontier_goal(f & ~ignore & (np.arange(64)[:, None] > 30), dist) is None


def test_the_rim_is_a_goal_only_with_unseen_space_behind_it():
    """A room seen free up to row 30; past it, floor seen only as points (observed, never carved
    free) leads to space never observed: no frontier, yet the rim is a goal. A strip of such floor
    boxed in by obstacles hides nothing: no goal, the room may close."""
    h = w = 64
    free = np.zeros((h, w), bool)
    free[32:63, 1:63] = True                          # the seen-free room, wall to wall
    blocked = np.zeros((h, w), bool)
    blocked[[0, -1], :] = blocked[:, [0, -1]] = True  # outer walls
    explored = free.copy()
    explored[20:32, 1:63] = True                      # points only: observed, not free
    region = free.copy()
    dist = np.full((h, w), np.inf)
    dist[region] = 5.0
    calls = []

    def goal_of(mask, d):
        calls.append(mask.copy())
        return fr.frontier_goal(mask, d)

    goal, d = fr.rim_goal(region, blocked, explored, dist, goal_of)
    assert goal is not None and 31 <= goal[0] < 32          # on the rim row next to the room
    assert np.isfinite(d[31, 1:63]).all() and d[31, 10] == pytest.approx(6.0)   # one step past the room
    assert not (calls[0] & region).any()
    boxed = blocked.copy()
    boxed[19, :] = True                                # walled off beyond row 19, and that part seen
    explored2 = explored.copy()
    explored2[1:19, 1:63] = True
    goal, d = fr.rim_goal(region, boxed, explored2, dist, goal_of)
    assert goal is None and d is dist


def test_robot_distances_on_a_window_equal_the_whole_map_bit_for_bit():
    """Each map's traversable cells inside a window: the field solved there equals the whole map's
    (fresh random rooms with obstacles, cells touching the window's edge, a batch pad); a room that
    does not fit falls back to the whole map. Fails if the window's edge acted unlike a blocked cell."""
    rng = np.random.default_rng()
    b, h, w, win = 4, 72, 90, 40
    trav = np.zeros((b, h, w), bool)
    seeds = np.zeros((b, 2), np.int32)
    for i in range(3):
        r0, c0 = rng.integers(0, h - win + 1), rng.integers(0, w - win + 1)
        room = rng.random((win, win)) > 0.25                   # clutter
        room[0, :] = room[-1, :] = room[:, 0] = room[:, -1] = True   # cells on all four window edges
        trav[i, r0:r0 + win, c0:c0 + win] = room
        seeds[i] = np.argwhere(trav[i])[rng.integers(trav[i].sum())]
    # slot 3: a padded slot (nothing traversable, seed at the corner)
    whole = fr.robot_distances(trav, seeds, window=0)
    assert fr.distance_windows(trav, (win, win)) is not None
    np.testing.assert_array_equal(fr.robot_distances(trav, seeds, window=win), whole)
    assert np.isfinite(whole[:3]).sum() > 3 * 500 and not np.isnan(whole).any()
    wide = trav.copy()
    wide[0, 5, 2:2 + win + 5] = True                              # wider than the window: whole map
    assert fr.distance_windows(wide, (win, win)) is None
    np.testing.assert_array_equal(fr.robot_distances(wide, seeds, window=win),
                                  fr.robot_distances(wide, seeds, window=0))


def test_room_regions_on_a_window_equal_the_whole_map_bit_for_bit():
    """Fresh random cluttered maps with unknown patches: the wavefront on the smallest window that
    holds each map's wave cells one cell inside (first size, the next size for a wider room, a room on
    the map's edge, one exactly as wide as the first window, past every size) gives the whole map's
    region and frontier bit for bit; a pad slot (no free cell) too. Fails if the window lost the
    frontier's ring around the region (no margin) or shifted the seed."""
    rng = np.random.default_rng()
    b, h, w, win = 5, 72, 90, 24
    free = np.zeros((b, h, w), bool)
    seeds = np.zeros((b, 2), np.int32)
    for i, size in enumerate((20, 30, 24, 50)):
        r0, c0 = rng.integers(1, h - size), rng.integers(1, w - size)
        if i == 1:
            r0 = 0                                       # on the map's edge
        room = rng.random((size, size)) > 0.2
        room[0, :] = room[-1, :] = room[:, 0] = room[:, -1] = True   # the region reaches all four sides
        free[i, r0:r0 + size, c0:c0 + size] = room
        seeds[i] = np.argwhere(free[i])[rng.integers(free[i].sum())]
    blocked = ~free & (rng.random((b, h, w)) > 0.5)
    unknown = ~free & ~blocked
    region, frontier = fr.room_regions(free, blocked, unknown, seeds, window=0)
    assert region[:4].sum() > 100 and frontier[:4].sum() > 20
    sizes = [fr._windows(free[i:i + 1], win, 1) for i in range(4)]
    assert [s[0] if s else None for s in sizes] == [(24, 24), (48, 48), (48, 48), None]
    got = fr.room_regions(free, blocked, unknown, seeds, window=win)
    np.testing.assert_array_equal(got[0], region)
    np.testing.assert_array_equal(got[1], frontier)
    for i in range(4):   # one map at a time: each on its own window size
        one = fr.room_regions(free[i:i + 1], blocked[i:i + 1], unknown[i:i + 1], seeds[i:i + 1], window=win)
        np.testing.assert_array_equal(one[0][0], region[i])
        np.testing.assert_array_equal(one[1][0], frontier[i])


def test_goal_distance_is_rim_distances_at_the_goal_on_fresh_random_maps():
    """On random regions and fields: a cell inside region + frontier keeps its distance, a rim cell
    the field leaves infinite gets ``rim_distances``' one step beyond its nearest region cell."""
    rng = np.random.default_rng()
    for _ in range(20):
        region = rng.random((24, 31)) < 0.5
        dist = np.where(region | (rng.random(region.shape) < 0.2), rng.uniform(0, 50, region.shape), np.inf)
        rim = fr.open_rim(region, np.zeros_like(region))
        want = fr.rim_distances(dist, region, rim)
        for r, c in np.argwhere(rim | np.isfinite(dist)):
            assert fr.goal_distance(dist, region, (r + 0.5, c + 0.5)) == pytest.approx(want[r, c])
        assert fr.goal_distance(dist, None, (0, 0)) == dist[0, 0]


def test_a_long_corridor_gets_a_window_of_the_whole_width_and_the_same_fields():
    """A region long along one axis and narrow along the other (a corridor) is cut to the smallest
    ladder length across it and the map's own along it: a rectangle, not the whole map. The robot's
    distances and the wavefront there equal the whole map's bit for bit, on fresh random corridors
    along either axis."""
    rng = np.random.default_rng()
    h, w, win = 72, 90, 24
    for axis in (0, 1):
        trav = np.zeros((2, h, w), bool)
        seeds = np.zeros((2, 2), np.int32)
        for i in range(2):
            length, width = (int(rng.integers(60, 70)), int(rng.integers(6, 20))) if axis == 0 else \
                (int(rng.integers(6, 20)), int(rng.integers(75, 88)))
            r0, c0 = rng.integers(0, h - length + 1), rng.integers(0, w - width + 1)
            trav[i, r0:r0 + length, c0:c0 + width] = rng.random((length, width)) > 0.2
            seeds[i] = np.argwhere(trav[i])[rng.integers(trav[i].sum())]
        size, _ = fr._windows(trav, win)
        assert size == ((h, win) if axis == 0 else (win, w))
        np.testing.assert_array_equal(fr.robot_distances(trav, seeds, window=win),
                                      fr.robot_distances(trav, seeds, window=0))
        blocked = ~trav & (rng.random((2, h, w)) > 0.5)
        unknown = ~trav & ~blocked
        got = fr.room_regions(trav, blocked, unknown, seeds, window=win)
        want = fr.room_regions(trav, blocked, unknown, seeds, window=0)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
