"""Rooms split at their passages in the topology (issue 14, ``explore.rooms.split``): online, so that
a region that turns out to be two rooms is explored as two, and on the final map; door edges go to
the part they lie in; an online cut the final map does not make is merged back."""

import numpy as np
from helpers import OPEN_PLAN, region_from, rooms, with_distances
from scipy import ndimage

from roomseg_jax.explore.policy import room_policy as pol
from roomseg_jax.explore.rooms import split as rs
from roomseg_jax.explore.rooms.final import final_labels
from roomseg_jax.explore.rooms.passages import PassageParams, split_region
from roomseg_jax.explore.rooms.topology import EXPLORED, EXPLORING, UNEXPLORED, TopologyMap
from roomseg_jax.explore.types import Door, GoalKind, ScanContext


LEFT, RIGHT = np.array([60.5, 60.5]), np.array([60.5, 170.5])


def _exploring(region):
    topo = TopologyMap(LEFT)
    topo.graph.nodes[0]["region"] = region.copy()
    return topo


def _split_now(free, explored, wall, robot=LEFT, refused=()):
    topo = _exploring(region_from(free & explored, np.zeros_like(free), robot))
    added = rs.split_current(topo, explored & ~wall, wall, explored, free & explored, robot, PassageParams(), 3,
                             refused)
    return topo, added


def test_the_exploring_room_is_split_online_at_an_open_plan_opening():
    """The robot's part keeps the node (exploring, its region cut to the part); the other part is a
    new unexplored room behind a passage edge, reached through the passage's waypoints."""
    topo, added = _split_now(OPEN_PLAN, np.ones_like(OPEN_PLAN), ~OPEN_PLAN)
    assert len(added) == 1 and added[0].kind == "passage" and 1.5 <= added[0].width_m <= 2.3
    assert topo.graph.number_of_nodes() == 2 and topo.current == 0
    assert topo.status(0) == EXPLORING and topo.status(1) == UNEXPLORED
    region = topo.graph.nodes[0]["region"]
    assert region[60, 60] and not region[60, 170]
    seed = topo.graph.nodes[1]["seed"]
    assert OPEN_PLAN[int(seed[0]), int(seed[1])] and seed[1] > 116
    node, wps = topo.next_room(LEFT)
    assert node == 1 and wps[-1][1] > 113   # the waypoint on the far side of the passage


def test_a_narrowing_against_unobserved_space_is_not_cut_online():
    """One large room, its right half seen only through a 1.5 m strip: the observed free space
    narrows there, but the strip's sides are unobserved, not walls. The same rule on the observed
    cells alone (unobserved as wall, as on a final map) would cut it."""
    room = rooms((10, 110, 10, 216))
    explored = rooms((0, 140, 0, 110)) | rooms((52, 82, 0, 200))
    wall = ~room & explored
    topo, added = _split_now(room, explored, wall)
    assert added == [] and topo.graph.number_of_nodes() == 1
    observed = room & explored
    assert len(np.unique(split_region(observed)[0])) > 2   # the check above can fail: the rule alone cuts


def test_a_refused_cut_is_not_made_again():
    """A passage a loop undid (its midpoint refused) is not cut again at the same place."""
    _, added = _split_now(OPEN_PLAN, np.ones_like(OPEN_PLAN), ~OPEN_PLAN)
    mid = (added[0].p + added[0].q) / 2
    topo, again = _split_now(OPEN_PLAN, np.ones_like(OPEN_PLAN), ~OPEN_PLAN, refused=[mid])
    assert again == [] and topo.graph.number_of_nodes() == 1


def _ctx(known, explored, wall, rc):
    return ScanContext(free=known, obstacle=~known & explored, explored=explored, robot_rc=rc, wall=wall)


def _select(passages):
    """Robot in the left room of the open-plan pair, the left room fully seen, the right room's far
    end unobserved: one select of the room policy."""
    unknown = np.zeros_like(OPEN_PLAN)
    unknown[:, 190:] = True
    known, explored = OPEN_PLAN & ~unknown, ~unknown
    wall = ~OPEN_PLAN & explored

    def recompute(walls, seed_rc=None):
        region = region_from(known, walls, LEFT if seed_rc is None else seed_rc)
        return region, unknown & ndimage.binary_dilation(region, np.ones((3, 3), bool))

    recompute = with_distances(recompute)
    policy = pol.RoomPolicy(LEFT, OPEN_PLAN.shape, passages=passages)
    ctx = _ctx(known, explored, wall, LEFT)
    region, frontier, dist = recompute(policy.walls(ctx), distances=True)
    return policy, policy.select(ctx, region, frontier, dist, recompute)


def test_a_room_split_online_is_explored_as_two_rooms():
    """Online: the left part is finished, so the robot heads for the right part as the next room
    through the passage. Without the online split (the final map's split only) the pair is one room
    and the robot chases the frontier at the right room's far end from where it stands."""
    policy, goal = _select(PassageParams())
    assert goal.kind == GoalKind.NEXT_ROOM and goal.node == 1
    assert policy.topo.status(0) == EXPLORED and policy.topo.doors[0].kind == "passage"
    _, goal = _select(PassageParams(online=False))
    assert goal.kind == GoalKind.FRONTIER


def _three_rooms():
    """The open-plan pair, and a third room right of it behind a door in the right room's wall."""
    free = OPEN_PLAN | rooms((10, 110, 222, 255), (50, 70, 216, 222))
    door = Door(np.array([50.0, 219.0]), np.array([70.0, 219.0]), np.array([[60.5, 210.5], [60.5, 230.5]]))
    topo = TopologyMap(LEFT)
    topo.connect(door, 0, 0, topo.add_node(np.array([60.5, 240.5]), EXPLORED))
    topo.set_explored(0)
    return free, topo


def test_the_final_split_gives_each_part_its_doors():
    """The final map's split of the pair: the door in the right room's wall goes to the right part's
    node, so the right room is a room of its own in the labels (left with the left part's node, the
    door's waypoint claimed the right part for it and the split changed no label)."""
    free, topo = _three_rooms()
    wall, explored = ~free, np.ones_like(free)
    labels = final_labels(topo, free, wall, explored, 3)
    assert len(np.unique(labels[labels > 0])) == 2
    added = rs.split_rooms(topo, labels, explored & ~wall, free)
    assert len(added) == 1
    right = next(n for n in topo.graph.nodes if n not in (0, 1))
    assert set(topo.graph.successors(1)) == {right} and topo.status(right) == EXPLORED
    labels = final_labels(topo, free, wall, explored, 3)
    assert len({labels[60, 60], labels[60, 170], labels[60, 240]}) == 3
    door_only = final_labels(topo, free, wall, explored, 3, kinds=("door",))
    assert door_only[60, 60] == door_only[60, 170] != door_only[60, 240]   # the paper's rooms


def test_the_final_map_decides_the_online_cuts():
    """Online passages are merged back at the end and the final map's split decides: a cut made
    online across a plain room (where a partial map narrowed) is gone, the open-plan opening is cut
    again, and its part's door edge goes with it."""
    free, topo = _three_rooms()
    wall, explored = ~free, np.ones_like(free)
    false_cut = Door(np.array([10.0, 60.0]), np.array([110.0, 60.0]), np.array([[60.5, 50.5], [60.5, 70.5]]),
                     source="passage", kind="passage")
    topo.connect(false_cut, 0, 0, topo.add_node(np.array([60.5, 30.5]), EXPLORED))
    assert rs.merge_online(topo) == [1] and topo.graph.number_of_nodes() == 2
    labels = final_labels(topo, free, wall, explored, 3)
    assert labels[60, 30] == labels[60, 90] == labels[60, 170]
    assert len(rs.split_rooms(topo, labels, explored & ~wall, free)) == 1
    labels = final_labels(topo, free, wall, explored, 3)
    assert labels[60, 30] == labels[60, 90] != labels[60, 170] != labels[60, 240]
    assert [d.kind for d in topo.doors.values()] == ["door", "passage"]


def test_part_at_finds_the_nearest_part_within_its_radius():
    parts = np.zeros((20, 20), np.int32)
    parts[5:10, 5:10] = 1
    parts[5:10, 13:18] = 2
    assert rs.part_at(parts, np.array([7.5, 7.5])) == 1
    assert rs.part_at(parts, np.array([7.5, 11.5])) == 1 and rs.part_at(parts, np.array([7.5, 12.2])) == 2
    assert rs.part_at(parts, np.array([16.5, 1.5])) == 0 and rs.part_at(parts, np.array([7.5, 11.5]), 0) == 0


def test_a_narrowing_between_tall_shelves_is_no_passage_where_the_map_knows_what_reaches_the_ceiling():
    """One 5 m room narrowed to 1.5 m by two tall shelves (the wall-only map sees them: they rise
    above its band's foot) and the open-plan pair with its 2 m opening between walls. Given the
    ceiling-high points (walls only), the shelves' narrowing is cut neither online nor on the final
    map, the pair's opening still is; without them the shelves cut the room."""
    one_room = rooms((10, 110, 10, 210))
    shelves = np.zeros_like(one_room)
    shelves[10:45, 105:114] = True
    shelves[75:110, 105:114] = True
    free, explored = one_room & ~shelves, np.ones_like(one_room)
    wall = ~free
    walls_only = ndimage.binary_dilation(~one_room) & ~shelves   # the points land on the walls' faces

    def final(tall):
        topo = TopologyMap(np.array([60.5, 40.5]))
        topo.set_explored(0)
        labels = final_labels(topo, free, wall, explored, 3)
        return rs.split_rooms(topo, labels, explored & ~wall, free, tall=tall)

    assert len(final(None)) == 1 and final(walls_only) == []
    topo = _exploring(region_from(free, np.zeros_like(free), np.array([60.5, 40.5])))
    assert rs.split_current(topo, free, wall, explored, free, np.array([60.5, 40.5]), PassageParams(), 3,
                            tall=walls_only) == []
    pair_tall = ndimage.binary_dilation(~OPEN_PLAN)
    topo = TopologyMap(LEFT)
    topo.set_explored(0)
    labels = final_labels(topo, OPEN_PLAN, ~OPEN_PLAN, np.ones_like(OPEN_PLAN), 3)
    assert len(rs.split_rooms(topo, labels, OPEN_PLAN, OPEN_PLAN, tall=pair_tall)) == 1
    off = PassageParams(tall_ends=False)
    topo = TopologyMap(np.array([60.5, 40.5]))
    topo.set_explored(0)
    labels = final_labels(topo, free, wall, explored, 3)
    assert len(rs.split_rooms(topo, labels, explored & ~wall, free, off, tall=walls_only)) == 1


def _divided(parts, free, seed, doors, cuts, keep):
    """(nodes, edges, passages) of ``divide_node`` on a one-room topology with ``doors`` out of it."""
    topo = TopologyMap(np.asarray(seed, np.float64))
    topo.graph.nodes[0]["region"] = parts > 0
    for d in doors:
        topo.connect(d, 0, 0, topo.add_node(d.waypoints[1].astype(np.float64), EXPLORED))
    added = rs.divide_node(topo, 0, parts, cuts, free, keep, EXPLORING)
    nodes = {n: (d["seed"].tolist(), None if d["region"] is None else d["region"].tobytes())
             for n, d in topo.graph.nodes(data=True)}
    edges = sorted((u, v, k, d["waypoint"].tolist()) for u, v, k, d in topo.graph.edges(keys=True, data=True))
    return nodes, edges, [(a.p.tolist(), a.q.tolist(), a.waypoints.tolist()) for a in added]


def test_divide_node_on_the_parts_box_equals_the_whole_map(monkeypatch):
    """``divide_node`` finds each part's cells on the parts' box: the same nodes, seeds, door edges,
    regions and passages as on the whole map (``box`` widened to the map, the computation before),
    on fresh random partitions, some touching the map's edge, with doors and cuts between parts."""
    from roomseg_jax.explore.rooms.passages import Passage
    rng = np.random.default_rng()
    for trial in range(6):
        h, w = (int(x) for x in rng.integers(60, 120, 2))
        parts = np.zeros((h, w), np.int32)
        r0, c0 = (0, 0) if trial % 2 else (int(rng.integers(2, 10)), int(rng.integers(2, 10)))
        r1, c1 = int(rng.integers(h - 10, h + 1)), int(rng.integers(w - 10, w + 1))
        mid = int(rng.integers(c0 + 15, c1 - 15))
        parts[r0:r1, c0:mid] = 1
        parts[r0:r1, mid:c1] = 2
        if trial % 3 == 0:
            parts[r0:(r0 + r1) // 2, mid:c1] = 3
        free = rng.random((h, w)) < 0.95
        seed = [r0 + 3.5, c1 - 3.5]   # in part 2: moves to part 1's deepest cell
        doors = [Door(np.array([r0 + 5.0, c0]), np.array([r0 + 15.0, c0]),
                      np.array([[r0 + 10.5, c0 + 4.5], [r0 + 10.5, max(c0 - 4.5, 0.5)]])),
                 Door(np.array([r1 - 15.0, c1 - 1]), np.array([r1 - 5.0, c1 - 1]),
                      np.array([[r1 - 10.5, c1 - 5.5], [r1 - 10.5, min(c1 + 3.0, w - 1)]]))]
        cuts = [Passage(np.array([r0, mid], np.float64), np.array([r1 - 1, mid], np.float64), 1.0)]
        got = _divided(parts, free, seed, doors, cuts, keep=1)
        with monkeypatch.context() as m:
            m.setattr(rs, "box", lambda mask, margin: ((0, mask.shape[0]), (0, mask.shape[1])))
            want = _divided(parts, free, seed, doors, cuts, keep=1)
        assert got == want
        assert len(got[0]) >= 4 and got[2]   # new part nodes and a passage were made
