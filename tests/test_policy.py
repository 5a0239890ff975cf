"""The four rules of the exploration policy (paper Sec. III-D) and the RoomPolicy selector."""

import dataclasses

import numpy as np
import pytest
from scipy import ndimage
from helpers import S, cell, door_from, parse, region_from, scan, with_distances

from roomseg_jax.explore.policy import room_policy as pol
from roomseg_jax.explore.rooms.topology import EXPLORED, EXPLORING, TopologyMap


def test_rule_escape_goes_back_to_the_original_room():
    free, doors = parse()
    topo = TopologyMap(cell(3, 3))
    scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    rc = cell(2, 10)  # in room B while exploring room A (node 0)
    res = scan(topo, free, rc, [])
    goal = pol.decide(topo, res, frontier_goal=np.array([5.0, 60.0]), robot_rc=rc)
    assert goal.kind == pol.GoalKind.ESCAPE and goal.node == 0
    # nearest anchor of node 0 = the A-side waypoint of door 1
    np.testing.assert_allclose(goal.target_rc, doors["1"].waypoints[0])


def test_rule_keep_exploring_while_a_frontier_is_left():
    free, doors = parse()
    topo = TopologyMap(cell(3, 3))
    res = scan(topo, free, cell(3, 3), [doors["1"], doors["2"]])
    goal = pol.decide(topo, res, frontier_goal=np.array([10.0, 10.0]), robot_rc=cell(3, 3))
    assert goal.kind == pol.GoalKind.FRONTIER and topo.status(0) == EXPLORING
    np.testing.assert_allclose(goal.target_rc, [10, 10])


def test_rule_next_room_when_the_room_is_finished():
    free, doors = parse()
    topo = TopologyMap(cell(3, 3))
    res = scan(topo, free, cell(5, 5), [doors["1"], doors["2"]])
    goal = pol.decide(topo, res, frontier_goal=None, robot_rc=cell(5, 5))
    assert goal.kind == pol.GoalKind.NEXT_ROOM
    assert topo.status(0) == EXPLORED and topo.current == goal.node == 2  # door 2 is nearer (5, 5)
    np.testing.assert_allclose(goal.target_rc, doors["2"].waypoints[1])


def test_rule_done_when_every_room_is_explored():
    free, doors = parse()
    topo = TopologyMap(cell(3, 3))
    res = scan(topo, free, cell(3, 3), [])
    goal = pol.decide(topo, res, frontier_goal=None, robot_rc=cell(3, 3))
    assert goal.kind == pol.GoalKind.DONE and topo.all_explored()


def _ctx(free, rc, new_doors):
    return pol.ScanContext(free=free, obstacle=~free, explored=free.copy(), robot_rc=rc, new_doors=new_doors)


def test_room_policy_explores_frontier_then_finishes():
    """A fully known single room with an unknown strip: frontier goal, then (strip gone) done."""
    free, _ = parse("#########\n#.......#\n#.......#\n#.......#\n#########")
    unknown = np.zeros_like(free)
    unknown[4:12, 20:28] = True  # unexplored corner of the room
    policy = pol.RoomPolicy(cell(1, 1), free.shape)
    rc = cell(1, 1)
    known = free & ~unknown
    ctx = _ctx(known, rc, [])
    walls = policy.walls(ctx)
    region = region_from(known, walls, rc)
    frontier = unknown & ndimage.binary_dilation(region, np.ones((3, 3), bool))
    dist = np.where(region | frontier, 1.0, np.inf)
    goal = policy.select(ctx, region, frontier, dist, recompute=None)
    assert goal.kind == pol.GoalKind.FRONTIER
    assert frontier[int(goal.target_rc[0]), int(goal.target_rc[1])]
    ctx = _ctx(free, rc, [])
    region = region_from(free, walls, rc)
    goal = policy.select(ctx, region, np.zeros_like(free), dist, recompute=None)
    assert goal.kind == pol.GoalKind.DONE


def _open_room():
    """A 3 x 7-cell room (no doors), its policy, the robot at its centre, its region, an empty frontier."""
    free, _ = parse("#########\n#.......#\n#.......#\n#.......#\n#########")
    policy = pol.RoomPolicy(cell(1, 1), free.shape)
    rc = np.array([6.0, 6.0])
    ctx = _ctx(free, rc, [])
    return free, policy, rc, ctx, region_from(free, policy.walls(ctx), rc), np.zeros_like(free)


def test_room_policy_does_not_close_a_room_on_a_small_frontier():
    """A 10-cell frontier (no DBSCAN cluster) far from the robot is still a goal; one within the
    blacklist radius of the robot (its scan just failed to clear it) is skipped: the room is done."""
    free, policy, rc, ctx, region, frontier = _open_room()
    frontier[14, 20:30] = True
    dist = np.where(region | frontier, 1.0, np.inf)
    goal = policy.select(ctx, region, frontier, dist, recompute=None)
    assert goal.kind == pol.GoalKind.FRONTIER and goal.target_rc[0] == 14.5
    ctx = _ctx(free, goal.target_rc, [])
    goal = policy.select(ctx, region, frontier, dist, recompute=None)
    assert goal.kind == pol.GoalKind.DONE


def test_room_policy_drops_a_missed_goal_only_without_progress():
    """A frontier goal missed within its step budget is kept while the robot gets closer, and
    blacklisted (the other cluster is chosen) once a rollout brings it no closer."""
    free, policy, rc, ctx, region, frontier = _open_room()
    frontier[14, 10:30] = True    # big cluster: chosen first
    frontier[2, 25:41] = True     # smaller one
    dist = np.where(region | frontier, 40.0, np.inf)
    first = policy.select(ctx, region, frontier, dist, recompute=None)
    assert first.kind == pol.GoalKind.FRONTIER and first.target_rc[0] == 14.5
    for d in (30.0, 20.0):   # two budgets missed, 10 cells of progress each: still the goal
        policy.report(first, reached=False)
        again = policy.select(ctx, region, frontier, np.where(region | frontier, d, np.inf), recompute=None)
        np.testing.assert_allclose(again.target_rc, first.target_rc)
    policy.report(again, reached=False)
    # the robot drove (a cell sideways) but got no nearer; a goal it never moved for is approached
    # instead (test_a_frontier_goal_the_planner_cannot_reach_is_approached_once)
    moved = dataclasses.replace(ctx, robot_rc=np.asarray(ctx.robot_rc, float) + [0.0, 1.0])
    other = policy.select(moved, region, frontier, np.where(region | frontier, 20.0, np.inf), recompute=None)
    assert other.kind == pol.GoalKind.FRONTIER and other.target_rc[0] == 2.5


def test_a_missed_rim_goal_is_kept_while_the_robot_gets_closer():
    """A rim goal (``frontiers.rim_goal``: a cell seen but never carved free, outside region +
    frontier, so the field is infinite there) is judged by the distance one step beyond the region,
    the distance it was chosen with: 10 cells nearer keeps it, no nearer drops it (on the raw field it
    was always dropped; docs/DECISIONS.md 5.5)."""
    free, policy, rc, ctx, region, frontier = _open_room()
    rim = np.argwhere(ndimage.binary_dilation(region, np.ones((3, 3), bool)) & ~region)[0] + 0.5
    for now, dropped in ((19.0, False), (29.5, True)):
        policy.blacklist[:] = False
        policy._missed, policy._goal_dist = rim, 30.0
        policy._judge_missed(np.where(region, now, np.inf), region)
        assert policy.blacklist[int(rim[0]), int(rim[1])] == dropped


@pytest.mark.parametrize("stop_check", [False, True])
def test_room_policy_gives_up_an_escape_it_could_not_drive(stop_check):
    """Outside its room (crossed door 1 into B): ESCAPE; once that way back is missed, the next scan
    still outside gives up escaping and carries on from the room it stands in. A is given up with its
    frontier strip unseen: with nothing else left, the stop check reopens it (a route there may
    still be driven), once; the paper's stop ends the episode, the room reported as left."""
    free, doors = parse()
    policy = pol.RoomPolicy(cell(3, 3), free.shape, policy_params=pol.PolicyParams(stop_check=stop_check))
    left = np.zeros_like(free)
    left[24, 6:22] = True   # room A still has a frontier: it stays the room being explored

    def recompute(walls, rc, seed_rc=None):
        region = region_from(free, walls, rc if seed_rc is None else seed_rc)
        return region, left & region

    def select_at(rc, new_doors):
        ctx = _ctx(free, rc, new_doors)
        region, frontier = recompute(policy.walls(ctx), rc)
        return policy.select(ctx, region, frontier, np.where(region, 1.0, np.inf),
                             recompute=with_distances(lambda walls, seed_rc=None: recompute(walls, rc, seed_rc)))

    first = select_at(cell(1, 1), [doors["1"], doors["2"]])
    assert first.kind == pol.GoalKind.FRONTIER
    goal = select_at(cell(2, 10), [])
    assert goal.kind == pol.GoalKind.ESCAPE and goal.node == 0
    policy.report(goal, reached=False)
    goal = select_at(cell(2, 10), [])
    assert goal.kind != pol.GoalKind.ESCAPE and policy.given_up == {0: "could not get back"}
    if not stop_check:
        assert goal.kind == pol.GoalKind.DONE and policy.topo.status(0) == EXPLORED
        assert [r["node"] for r in policy.rooms_left()] == [0]
        return
    assert goal.kind == pol.GoalKind.NEXT_ROOM and goal.node == 0 and policy.reopened == {0: 1}
    policy.report(goal, reached=False)
    goal = select_at(cell(2, 10), [])          # the trip back missed: an escape again, then given up
    assert goal.kind == pol.GoalKind.ESCAPE and goal.node == 0
    policy.report(goal, reached=False)
    goal = select_at(cell(2, 10), [])
    assert goal.kind == pol.GoalKind.DONE and policy.topo.status(0) == EXPLORED
    assert policy.rooms_left() == [dict(node=0, reason="could not get back", doors=[0, 1])]


TWO_ROOMS = """
#################
#......#........#
#......#........#
#......1........#
#......#........#
#......#........#
#################
"""


def _view(known, unknown, rc):
    """The runner's ``recompute(walls, seed_rc=None) -> (region, frontier)`` on a map that has seen
    ``known`` (free cells) and not ``unknown``, the wave from ``rc`` unless a seed is given."""
    def recompute(walls, seed_rc=None):
        region = region_from(known, walls, rc if seed_rc is None else seed_rc)
        return region, unknown & ndimage.binary_dilation(region, np.ones((3, 3), bool))
    return with_distances(recompute)


def _finish_room_a(unknown_in_b=None, skip=True, plan=TWO_ROOMS, rc=cell(3, 3)):
    """Robot in room A (left) sees door 1 and, through it, room B; A has no frontier left.
    Returns (goal, policy, door) of the select after that scan."""
    free, doors = parse(plan)
    unknown = np.zeros_like(free) if unknown_in_b is None else unknown_in_b(free)
    known = free & ~unknown
    rules = pol.PolicyParams(skip_seen_rooms=skip)
    policy = pol.RoomPolicy(rc, free.shape, policy_params=rules)
    recompute = _view(known, unknown, rc)
    ctx = _ctx(known, rc, [doors["1"]])
    region, _ = recompute(policy.walls(ctx))
    goal = policy.select(ctx, region, np.zeros_like(free), np.where(region, 1.0, np.inf), recompute)
    return goal, policy, doors["1"]


def test_a_room_seen_whole_through_its_door_is_not_visited():
    goal, policy, door = _finish_room_a()
    assert goal.kind == pol.GoalKind.DONE and policy.topo.all_explored()
    b = policy.topo.graph.nodes[1]["region"]
    assert b is not None and b.sum() >= policy.min_room_cells
    assert in_region_of(b, door.waypoints[1]) and not in_region_of(b, door.waypoints[0])


def test_a_room_with_unknown_space_behind_its_door_is_still_visited():
    def corner(free):
        u = np.zeros_like(free)
        u[4:16, 50:64] = free[4:16, 50:64]   # a 12 x 14-cell unseen corner of room B
        return u
    goal, policy, door = _finish_room_a(corner)
    assert goal.kind == pol.GoalKind.NEXT_ROOM and goal.node == 1
    np.testing.assert_allclose(goal.target_rc, door.waypoints[1])


def test_skip_seen_rooms_off_keeps_the_papers_visit():
    goal, _, door = _finish_room_a(skip=False)
    assert goal.kind == pol.GoalKind.NEXT_ROOM and goal.node == 1


def test_an_escape_from_a_room_with_nothing_left_carries_on_where_it_stands():
    """Outside its room (crossed door 1 into B) with nothing left to see in room A: no way back."""
    free, doors = parse()
    policy = pol.RoomPolicy(cell(3, 3), free.shape)
    none = np.zeros_like(free)
    frontier_a = np.zeros_like(free)
    frontier_a[24, 6:22] = True

    def select_at(rc, new_doors, left):
        ctx = _ctx(free, rc, new_doors)
        rec = with_distances(lambda walls, seed_rc=None: (
            region_from(free, walls, rc if seed_rc is None else seed_rc), left))
        region = rec(policy.walls(ctx))[0]
        return policy.select(ctx, region, left & region, np.where(region, 1.0, np.inf), recompute=rec)

    assert select_at(cell(1, 1), [doors["1"], doors["2"]], frontier_a).kind == pol.GoalKind.FRONTIER
    goal = select_at(cell(2, 10), [], none)    # in B, and A's strip has been seen meanwhile
    assert goal.kind != pol.GoalKind.ESCAPE and policy.topo.status(0) == EXPLORED
    assert policy.topo.current != 0


def in_region_of(region, rc):
    return bool(region[int(rc[0]), int(rc[1])])


def test_a_seen_room_whose_rim_hides_nothing_is_not_visited():
    """Room B seen through door 1, its far strip against the outer wall only as depth points (observed,
    never carved free): that rim borders no unseen space, so B needs no visit."""
    free, doors = parse(TWO_ROOMS)
    strip = np.zeros_like(free)
    strip[:, 15 * S:16 * S] = free[:, 15 * S:16 * S]
    known = free & ~strip
    rc = cell(3, 3)
    policy = pol.RoomPolicy(rc, free.shape)

    @with_distances
    def recompute(walls, seed_rc=None):
        return region_from(known, walls, rc if seed_rc is None else seed_rc), np.zeros_like(free)

    ctx = pol.ScanContext(free=known, obstacle=~free, explored=np.ones_like(free), robot_rc=rc,
                          new_doors=[doors["1"]])
    region_b = region_from(known, policy.walls(ctx), cell(3, 12))
    blocked = ndimage.binary_dilation(~free, np.ones((3, 3), bool)) | policy.walls(ctx)
    assert (pol.fr.open_rim(region_b, blocked) & strip).sum() >= policy.frontier_params.min_samples  # a cluster's worth
    region, _ = recompute(policy.walls(ctx))
    goal = policy.select(ctx, region, np.zeros_like(free), np.where(region, 1.0, np.inf), recompute)
    assert goal.kind == pol.GoalKind.DONE and policy.topo.all_explored()


def test_a_next_room_trip_cut_short_is_resumed_while_it_progresses():
    """NEXT_ROOM to B ended outside its radius (step budget), the robot still in A: nearer than when
    it was sent, the same trip goes on (not an escape, whose miss would give B up unvisited); no
    nearer, the escape rule takes over as before."""
    free, doors = parse(TWO_ROOMS)
    unknown = np.zeros_like(free)
    unknown[4:16, 50:64] = free[4:16, 50:64]          # B has an unseen corner: it must be visited
    known = free & ~unknown

    def run(second_rc):
        policy = pol.RoomPolicy(cell(3, 3), free.shape)

        def select_at(rc, new_doors):
            recompute = _view(known, unknown, rc)
            ctx = _ctx(known, rc, new_doors)
            region, frontier = recompute(policy.walls(ctx))
            return policy.select(ctx, region, frontier & region, np.where(region, 1.0, np.inf), recompute)

        goal = select_at(cell(3, 3), [doors["1"]])
        assert goal.kind == pol.GoalKind.NEXT_ROOM and goal.node == 1
        policy.report(goal, reached=False)
        return goal, select_at(second_rc, [])

    sent, again = run(cell(3, 5))                       # 2 text cells (8 grid cells) nearer
    assert again.kind == pol.GoalKind.NEXT_ROOM and again.node == 1
    np.testing.assert_allclose(again.target_rc, sent.target_rc)
    _, stuck = run(cell(3, 3))                          # no nearer: back to the paper's escape rule
    assert stuck.kind == pol.GoalKind.ESCAPE


def test_a_room_whose_view_leaks_into_another_is_skipped_only_when_nothing_is_left():
    """Room B's wavefront from its seed runs through an opening no door was found in (row 5 of the
    wall) into room A, whose anchor it then holds. With no unseen space anywhere in that union, B
    needs no visit; its region is not stored (it holds A's cells). With an unseen corner in B it is
    still visited."""
    free, _ = parse(TWO_ROOMS)
    gap = free.copy()
    gap[5 * S:6 * S, 7 * S:8 * S] = True    # the undetected opening between A and B
    rc = cell(3, 3)
    corner = np.zeros_like(free)
    corner[4:16, 50:64] = True               # unseen until B's first scan
    goal, policy, _ = _finish_room_a(lambda free: corner)
    assert goal.kind == pol.GoalKind.NEXT_ROOM and goal.node == 1
    walls = policy.topo.door_walls(free.shape, policy.frontier_params.door_thickness)
    blocked = ndimage.binary_dilation(~gap, np.ones((3, 3), bool)) | walls
    b_view = region_from(gap, walls, policy.topo.graph.nodes[1]["seed"])
    assert in_region_of(b_view, rc)          # the leak: A's anchor is in B's view
    leaky_corner = corner & gap
    assert not policy._seen_from_outside(1, walls, blocked, gap & ~leaky_corner,
                                         _view(gap & ~leaky_corner, leaky_corner, rc))
    assert policy._seen_from_outside(1, walls, blocked, gap, _view(gap, np.zeros_like(free), rc))
    assert policy.topo.graph.nodes[1]["region"] is None


CLOSET = """
###########
#......#..#
#......1..#
#......#..#
###########
"""


def test_a_room_smaller_than_min_room_cells_is_visited_only_for_a_frontier_cluster():
    """Room B, behind door 1, is a closet smaller than ``min_room_cells``. Seen whole, or with a
    patch of unseen floor too small for a frontier cluster (the ragged edge of a furniture-boxed
    pocket), it is not visited and its region is not stored; with a cluster's worth of frontier
    (the sliver of a room the map does not know yet), it is."""
    free, doors = parse(CLOSET)

    def select(unknown):
        goal, policy, _ = _finish_room_a(lambda free: unknown, plan=CLOSET, rc=cell(2, 3))
        return goal, policy

    b = region_from(free, np.zeros_like(free), doors["1"].waypoints[1]) & (np.arange(free.shape[1]) >= 8 * S)
    assert 0 < b.sum() < pol.RoomPolicy(cell(2, 3), free.shape).min_room_cells
    goal, policy = select(np.zeros_like(free))
    assert goal.kind == pol.GoalKind.DONE and policy.topo.graph.nodes[1]["region"] is None
    patch = np.zeros_like(free)
    patch[1 * S:2 * S, 9 * S:10 * S] = True      # one text cell of B's floor: 12 frontier cells
    goal, _ = select(patch)
    assert goal.kind == pol.GoalKind.DONE
    rows = np.zeros_like(free)
    rows[1 * S:2 * S, 8 * S:10 * S] = True       # B's first and last rows: 16 frontier cells, one cluster
    rows[3 * S:4 * S, 8 * S:10 * S] = True
    goal, _ = select(rows)
    assert goal.kind == pol.GoalKind.NEXT_ROOM and goal.node == 1


def test_a_door_the_map_rejects_hides_nothing_behind_it():
    """A door line drawn across the only way on, both of its waypoints outside the region (one in a
    wall), is rejected by the topology map; the frontier behind it must still be this scan's goal.
    Before, the region and frontier of the scan came from the map with the rejected door drawn as a
    wall: no frontier, the room explored, the episode over with the room below unseen."""
    free, _ = parse("#########\n#.......#\n#.......#\n###..####\n#.......#\n#########")
    unknown = np.zeros_like(free)
    unknown[4 * S:5 * S] = free[4 * S:5 * S]      # the room below the opening: never seen
    known = free & ~unknown
    mid = np.array([3 * S + S / 2, 4 * S])
    ends = np.stack([mid - [0, S], mid + [0, S]])
    door = door_from(ends, np.stack([mid - [0, 2 * S], mid + [3, 0]]))
    assert not free[tuple(door.waypoints[0].astype(int))]  # in the wall beside the opening
    rc = cell(1, 2)
    policy = pol.RoomPolicy(rc, free.shape)
    recompute = _view(known, unknown, rc)
    ctx = pol.ScanContext(free=known, obstacle=~free, explored=known | ~free, robot_rc=rc, new_doors=[door])
    region, frontier = recompute(policy.walls(ctx))
    assert not frontier.any()                     # the drawn door hides the frontier
    goal = policy.select(ctx, region, frontier, np.where(region | frontier, 1.0, np.inf), recompute)
    assert policy.last_kept == []
    assert goal.kind == pol.GoalKind.FRONTIER and goal.target_rc[0] >= 3 * S


def _gap_room():
    """A room whose east wall (col 40) has a 4-cell gap: wide enough for the wavefront (obstacles grown
    by one cell), too narrow for the planner (two); a strip behind it seen through the gap."""
    shape = (24, 64)
    obstacle = np.zeros(shape, bool)
    obstacle[[0, -1], :] = obstacle[:, [0, -1]] = True
    obstacle[:, 40] = True
    obstacle[10:14, 40] = False
    explored = np.zeros(shape, bool)
    explored[:, :41] = True
    explored[8:16, 41:45] = True
    free = explored & ~obstacle
    region = free.copy()
    frontier = ~explored & ndimage.binary_dilation(region, np.ones((3, 3), bool))
    return obstacle, explored, free, region, frontier


@pytest.mark.parametrize("approach", [True, False])
def test_a_frontier_goal_the_planner_cannot_reach_is_approached_once(approach):
    """The robot did not move for a frontier goal behind a gap it does not fit through: the next goal
    is the cell nearest it that the robot can drive to (``RoomPolicy._approach``), in front of the gap;
    when that one gets no move either, no second approach follows. Off: the goal is only dropped."""
    obstacle, explored, free, region, frontier = _gap_room()
    rc = np.array([5.5, 5.5])
    # the strip behind the gap would make a view goal (``explore/policy/views.py``; tested below): off here
    rules = pol.PolicyParams(approach_unreachable=approach, view_goals=False)
    policy = pol.RoomPolicy(rc, free.shape, policy_params=rules)
    ctx = pol.ScanContext(free=free, obstacle=obstacle, explored=explored, robot_rc=rc)
    dist = np.where(region | frontier, 30.0, np.inf)
    first = policy.select(ctx, region, frontier, dist, recompute=None)
    assert first.kind == pol.GoalKind.FRONTIER and first.target_rc[1] > 40
    policy.report(first, reached=False)
    second = policy.select(ctx, region, frontier, dist, recompute=None)
    if not approach:
        assert second.kind == pol.GoalKind.DONE   # the only cluster was dropped untried
        return
    assert second.kind == pol.GoalKind.FRONTIER
    r, c = int(second.target_rc[0]), int(second.target_rc[1])
    grown = ndimage.binary_dilation(obstacle, np.ones((5, 5), bool))
    lab, _ = ndimage.label(~grown, structure=np.ones((3, 3), bool))
    assert lab[r, c] == lab[5, 5] > 0          # the planner can drive there ...
    assert c == 37 and 9 <= r <= 14             # ... and it is the reachable cell nearest the goal
    policy.report(second, reached=False)
    third = policy.select(ctx, region, frontier, dist, recompute=None)
    assert third.kind == pol.GoalKind.DONE      # one approach per unreachable goal, not a chain


def test_a_pocket_seen_only_through_a_gap_too_narrow_for_the_robot_gets_a_view_goal():
    """Issue 19: the gap room's strip behind the gap (a frontier the planner cannot reach, dropped
    untried) holds unseen floor: before the room closes, the policy drives to a cell of its region that
    sees into it (``views.view_goal``), with the view's tight success radius. Reached and scanned, the
    strip seen, the room closes; a pocket still unseen gets at most ``view_max_per_room`` views."""
    obstacle, explored, free, region, frontier = _gap_room()
    obstacle[1:23, 60] = True        # the space behind the gap: a pocket of 22 x 19 cells, mostly unseen
    rc = np.array([5.5, 5.5])
    rules = pol.PolicyParams(approach_unreachable=False, view_min_cells=50)
    policy = pol.RoomPolicy(rc, free.shape, policy_params=rules, view_range_cells=40.0)
    ctx = pol.ScanContext(free=free, obstacle=obstacle, explored=explored, robot_rc=rc)
    dist = np.where(region | frontier, 30.0, np.inf)
    first = policy.select(ctx, region, frontier, dist, recompute=None)
    assert first.kind == pol.GoalKind.FRONTIER and first.radius_cells is None
    policy.report(first, reached=False)
    view = policy.select(ctx, region, frontier, dist, recompute=None)
    assert view.kind == pol.GoalKind.FRONTIER and view.radius_cells == rules.view_radius_cells
    r, c = int(view.target_rc[0]), int(view.target_rc[1])
    assert region[r, c] and c < 40 and 5 <= r <= 18     # in the room, facing the gap
    policy.report(view, reached=True)
    seen = explored.copy()
    seen[1:23, 41:60] = True
    ctx = pol.ScanContext(free=seen & ~obstacle, obstacle=obstacle, explored=seen, robot_rc=view.target_rc)
    assert policy.select(ctx, region, np.zeros_like(frontier), dist, recompute=None).kind == pol.GoalKind.DONE
    # the pocket stays unseen (what hid it is no obstacle on the map): two views, then the room closes
    policy = pol.RoomPolicy(rc, free.shape, policy_params=rules, view_range_cells=40.0)
    ctx = pol.ScanContext(free=free, obstacle=obstacle, explored=explored, robot_rc=rc)
    goals = []
    for _ in range(6):   # the rim goal into the gap first (``frontiers.rim_goal``), then the views
        goals.append(policy.select(ctx, region, np.zeros_like(frontier), dist, recompute=None))
        policy.report(goals[-1], reached=True)
    assert sum(g.radius_cells is not None for g in goals) == 2
    assert goals[-1].kind == pol.GoalKind.DONE
