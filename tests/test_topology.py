"""Topology map (paper Sec. III-C) on small hand-made scenes: doors, loop, escape, merge, next room."""

import json

import numpy as np
import pytest

from helpers import S, cell, door_from, parse, scan

from roomseg_jax.explore.rooms.topology import EXPLORING, UNEXPLORED, TopologyMap, in_region

@pytest.fixture
def scene():
    return parse()


def test_new_door_creates_unexplored_node_with_two_directed_edges(scene):
    free, doors = scene
    topo = TopologyMap(cell(3, 3))
    res = scan(topo, free, cell(3, 3), [doors["1"]])
    assert res.rejected == [0]  # B is still reachable through door 2: door 1 alone separates nothing
    res = scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    assert res.added == [0, 1] and not res.escaped and res.robot_node == 0
    assert topo.status(0) == EXPLORING and topo.status(1) == UNEXPLORED
    g = topo.graph
    assert g.has_edge(0, 1, key=0) and g.has_edge(1, 0, key=0)
    # each edge holds the waypoint on its target side
    np.testing.assert_allclose(g.edges[0, 1, 0]["waypoint"], doors["1"].waypoints[1])
    np.testing.assert_allclose(g.edges[1, 0, 0]["waypoint"], doors["1"].waypoints[0])
    assert topo.graph.nodes[0]["region"][int(cell(1, 1)[0]), int(cell(1, 1)[1])]


def test_door_with_both_sides_in_one_region_is_rejected():
    # a "door" in the middle of an open room: the wavefront goes around it
    free = np.kron(np.array([list("#########"), list("#.......#"), list("#.......#"), list("#.......#"),
                             list("#########")]) != "#", np.ones((S, S), bool))
    d = door_from(np.array([[8.0, 10.0], [8.0, 14.0]]), np.array([[5.0, 12.0], [11.0, 12.0]]))
    topo = TopologyMap(cell(1, 1))
    res = scan(topo, free, cell(1, 1), [d])
    assert res.rejected == [0] and res.added == [] and len(topo.graph) == 1


def test_loop_two_doors_to_one_room_are_merged(scene):
    free, doors = scene
    topo = TopologyMap(cell(3, 3))
    scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    assert sorted(topo.graph.nodes) == [0, 1, 2]
    topo.set_explored(0)
    topo.enter(1)
    rc = doors["1"].waypoints[1]  # the robot stands at node 1's entry waypoint, inside room B
    res = scan(topo, free, rc, [])
    assert res.merged == [2] and not res.escaped
    assert sorted(topo.graph.nodes) == [0, 1]
    # both doors now join 0 and 1
    assert sorted(k for _, _, k in topo.graph.edges(keys=True)) == [0, 0, 1, 1]
    assert {(u, v) for u, v in topo.graph.edges()} == {(0, 1), (1, 0)}


def test_merge_moves_doors_of_the_dropped_node(scene):
    free, doors = scene
    topo = TopologyMap(cell(3, 3))
    scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    # node 2 also knows door 3 to room C (as if seen through door 2)
    n3 = topo.add_node(doors["3"].waypoints[1], UNEXPLORED)
    topo.connect(doors["3"], 2, 0, n3)
    topo.merge(1, 2)
    assert topo.graph.has_edge(1, n3) and topo.graph.has_edge(n3, 1) and 2 not in topo.graph
    assert topo.graph.has_edge(0, 1, key=1)  # door 2 rewired to node 1


def test_escape_when_robot_crossed_a_door(scene):
    free, doors = scene
    topo = TopologyMap(cell(3, 3))
    scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    # the robot walked through door 1 while still exploring node 0
    rc = cell(3, 12)
    res = scan(topo, free, rc, [doors["3"]])
    assert res.escaped and res.robot_node == 1 and topo.current == 0
    # the door seen during the escape hangs off the room the robot escaped into, not off node 0
    new = res.added[0]
    (u, v), = {(u, v) for u, v, k in topo.graph.edges(keys=True) if k == new and u == 1}
    assert topo.status(v) == UNEXPLORED and not topo.graph.has_edge(0, v)


def test_escape_into_unknown_space_makes_a_node_there(scene):
    free, doors = scene
    topo = TopologyMap(cell(3, 3))
    scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    res = scan(topo, free, cell(8, 3), [doors["3"]])  # in room C: no known node's anchor there
    assert res.escaped and topo.status(res.robot_node) == UNEXPLORED and res.robot_node not in (0, 1, 2)
    assert in_region(topo.graph.nodes[res.robot_node]["region"], cell(8, 3))


def line_topology():
    """0 -(near)- 1 -(near)- 3 and 0 -(far)- 2: hop count prefers 2, metric length prefers 3."""
    topo = TopologyMap([0.0, 0.0])

    def door(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return door_from(np.stack([(a + b) / 2 + [1, 0], (a + b) / 2 - [1, 0]]), np.stack([a, b]))

    n1 = topo.add_node([0, 6], UNEXPLORED)
    topo.connect(door([0, 4], [0, 6]), 0, 0, n1)
    n2 = topo.add_node([0, -100], UNEXPLORED)
    topo.connect(door([0, -98], [0, -100]), 0, 0, n2)
    n3 = topo.add_node([0, 14], UNEXPLORED)
    topo.connect(door([0, 12], [0, 14]), n1, 0, n3)
    return topo, n1, n2, n3


def test_next_room_uses_metric_length_not_hops():
    topo, n1, n2, n3 = line_topology()
    assert topo.next_room([0.0, 0.0])[0] == n1
    topo.set_explored(n1)
    node, wps = topo.next_room([0.0, 0.0])
    assert node == n3
    np.testing.assert_allclose(wps[-1], [0, 14])
    routes = topo.route_lengths(np.array([0.0, 0.0]))
    assert routes[n3][0] == pytest.approx(6 + 8)  # |robot - w(0->1)| + |w(0->1) - w(1->3)|
    assert routes[n2][0] == pytest.approx(100)


def test_shortest_open_tour_matches_brute_force():
    """Held-Karp's first stop starts an optimal open tour (all permutations), with some legs missing."""
    import itertools
    from roomseg_jax.explore.rooms.topology import shortest_open_tour
    rng = np.random.default_rng()
    for _ in range(40):
        n = int(rng.integers(1, 7))
        pts, robot = rng.uniform(0, 100, (n, 2)), rng.uniform(0, 100, 2)
        start = np.linalg.norm(pts - robot, axis=1)
        between = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        if n > 2:
            between[0, 1] = between[1, 0] = np.inf
        tour = lambda p: start[p[0]] + sum(between[a, b] for a, b in zip(p, p[1:]))  # noqa: E731
        best = min(tour(p) for p in itertools.permutations(range(n)))
        first = shortest_open_tour(start, between)
        assert min(tour(p) for p in itertools.permutations(range(n)) if p[0] == first) == pytest.approx(best)
    assert shortest_open_tour(np.array([3.0, 1.0]), np.full((2, 2), np.inf)) == 1  # no tour: cheapest leg


def test_next_room_tour_takes_the_room_left_behind_first():
    """Robot in room 0 between L (5 cells west) and R1 (4 east, R2 beyond it). Nearest goes R1, R2,
    then all the way back to L (31 cells); the tour goes L first (23 cells)."""
    topo = TopologyMap([0.0, 0.0])

    def door(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return door_from(np.stack([(a + b) / 2 + [1, 0], (a + b) / 2 - [1, 0]]), np.stack([a, b]))

    west = topo.add_node([0, -5], UNEXPLORED)
    topo.connect(door([0, -3], [0, -5]), 0, 0, west)
    r1 = topo.add_node([0, 4], UNEXPLORED)
    topo.connect(door([0, 2], [0, 4]), 0, 0, r1)
    r2 = topo.add_node([0, 13], UNEXPLORED)
    topo.connect(door([0, 11], [0, 13]), r1, 0, r2)
    assert topo.next_room([0.0, 0.0])[0] == r1
    node, wps = topo.next_room([0.0, 0.0], order="tour")
    assert node == west
    np.testing.assert_allclose(wps[-1], [0, -5])
    with pytest.raises(ValueError, match="order"):
        topo.next_room([0.0, 0.0], order="tsp")
    from roomseg_jax.explore.policy.room_policy import PolicyParams
    with pytest.raises(ValueError, match="next_room_order"):   # at the configuration, before any episode
        PolicyParams(next_room_order="tsp")


def test_node_zero_can_be_the_next_room():
    topo, n1, n2, n3 = line_topology()
    topo.graph.nodes[0]["status"] = UNEXPLORED
    topo.set_explored(n1)
    topo.enter(n3)
    topo.set_explored(n3)
    topo.set_explored(n2)
    node, _ = topo.next_room(np.array([0.0, 14.0]))
    assert node == 0


def test_json_is_node_link_in_map_coordinates(scene):
    free, doors = scene
    topo = TopologyMap(cell(3, 3))
    scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    data = json.loads(json.dumps(topo.to_json(lambda rc: [float(rc[1]) * 0.05, -float(rc[0]) * 0.05])))
    assert {n["id"] for n in data["nodes"]} == {0, 1, 2}
    link = next(l for l in data["links"] if l["source"] == 0)
    assert len(link["door_ends"]) == 2 and len(link["waypoint"]) == 2
    assert link["waypoint"][0] == pytest.approx(doors["1"].waypoints[1][1] * 0.05)


# A (top left) opens by door 1 onto B (top right); B by door 2 onto C (below).
CHAIN_PLAN = """
#############
#.....#.....#
#.....1.....#
#.....#.....#
#######2#####
#...........#
#############
"""


def test_an_escape_takes_the_new_room_out_of_the_old_rooms_region():
    """A room's region grown through its undetected door into the next room must lose that room on
    the escape, or, once explored, it is cut out of the next room's scans and rejects the doors
    found there (docs/DECISIONS.md 6.14)."""
    free, doors = parse(CHAIN_PLAN)
    topo = TopologyMap(cell(2, 2))
    scan(topo, free, cell(2, 2), [])              # no door yet: A's region runs through B into C
    assert in_region(topo.graph.nodes[0]["region"], cell(2, 9))
    rc = cell(2, 9)                               # in B; door 1 seen from there
    res = scan(topo, free, rc, [doors["1"]])
    assert res.escaped and res.robot_node != 0
    assert not topo.graph.nodes[0]["region"][int(rc[0]), int(rc[1])]
    assert in_region(topo.graph.nodes[0]["region"], cell(2, 2))
    topo.set_explored(0)                          # as the policy does: nothing left in A, carry on in B
    topo.enter(res.robot_node)
    res = scan(topo, free, rc, [doors["2"]])
    assert res.rejected == [] and len(res.added) == 1
    (_, c), = {(u, v) for u, v, k in topo.graph.edges(keys=True) if k == res.added[0] and u == topo.current}
    assert topo.status(c) == UNEXPLORED and in_region(np.asarray(free), doors["2"].waypoints[1])


def _draw_reference(mask, a, b, thickness, origin=(0, 0)):
    """``draw_segment`` one cell at a time: the square brush of ``thickness`` at each of the segment's
    half-cell samples (the loop the vectorised drawing replaced)."""
    h, w = mask.shape
    n = int(np.ceil(np.abs(b - a).max() * 2)) + 1
    half = (thickness - 1) // 2
    for t in np.linspace(0.0, 1.0, n):
        p = a * (1 - t) + b * t
        for dr in range(-half, half + 1):
            for dc in range(-half, half + 1):
                r, c = int(np.floor(p[0])) + dr - origin[0], int(np.floor(p[1])) + dc - origin[1]
                if 0 <= r < h and 0 <= c < w:
                    mask[r, c] = True


def test_draw_segment_equals_a_cell_by_cell_reference_on_fresh_random_segments():
    """Fresh random segments (off the map in part, degenerate, thicknesses 1-5, windows with an
    origin): the same cells as the reference."""
    from roomseg_jax.morphology import draw_segment
    rng = np.random.default_rng()
    for _ in range(200):
        h, w = (int(x) for x in rng.integers(5, 60, 2))
        a, b = rng.uniform(-10, 70, 2), rng.uniform(-10, 70, 2)
        if rng.random() < 0.1:
            b = a.copy()
        thickness = int(rng.integers(1, 6))
        origin = (int(rng.integers(-5, 10)), int(rng.integers(-5, 10))) if rng.random() < 0.5 else (0, 0)
        got, want = np.zeros((h, w), bool), np.zeros((h, w), bool)
        draw_segment(got, a, b, thickness, origin)
        _draw_reference(want, a, b, thickness, origin)
        np.testing.assert_array_equal(got, want)


def test_door_walls_follow_the_doors_after_each_change():
    """``door_walls`` keeps its last drawing: it must still change with every added, moved or
    removed door, per shape, thickness and kinds, and callers may draw on what it returns."""
    import dataclasses

    from roomseg_jax.morphology import draw_segment

    def fresh(topo, shape, thickness, kinds=("door", "passage")):
        m = np.zeros(shape, bool)
        for d in topo.doors.values():
            if d.kind in kinds:
                draw_segment(m, d.ends[0], d.ends[1], thickness)
        return m

    topo = TopologyMap((5.0, 5.0))
    shape = (40, 50)
    np.testing.assert_array_equal(topo.door_walls(shape, 3), np.zeros(shape, bool))
    topo.doors[0] = door_from([[10, 10], [10, 20]], [[8, 15], [12, 15]])
    first = topo.door_walls(shape, 3)
    np.testing.assert_array_equal(first, fresh(topo, shape, 3))
    first[:] = True                                        # a caller draws on its copy
    np.testing.assert_array_equal(topo.door_walls(shape, 3), fresh(topo, shape, 3))
    topo.doors[1] = dataclasses.replace(door_from([[20, 30], [30, 30]], [[25, 28], [25, 32]]), kind="passage")
    np.testing.assert_array_equal(topo.door_walls(shape, 3), fresh(topo, shape, 3))
    np.testing.assert_array_equal(topo.door_walls(shape, 3, ("door",)), fresh(topo, shape, 3, ("door",)))
    np.testing.assert_array_equal(topo.door_walls(shape, 5), fresh(topo, shape, 5))
    np.testing.assert_array_equal(topo.door_walls((60, 60), 3), fresh(topo, (60, 60), 3))
    np.testing.assert_array_equal(topo.door_walls(shape, 3), fresh(topo, shape, 3))
    topo.doors[0] = door_from([[12, 10], [12, 22]], [[10, 15], [14, 15]])   # moved, same id
    np.testing.assert_array_equal(topo.door_walls(shape, 3), fresh(topo, shape, 3))
    del topo.doors[1]
    np.testing.assert_array_equal(topo.door_walls(shape, 3), fresh(topo, shape, 3))
