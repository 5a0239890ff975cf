"""The stop condition (issue 19): "all rooms explored" only when every room was visited or its whole
area observed; otherwise the episode goes on, or ends saying which rooms it left.

The case behind it (development office 107, start 1, detector doors): a long corridor with rooms off
both sides, each seen from the corridor only as a wedge through its door. The robot, boxed in between
two pieces of furniture in the last room it entered, missed its trip to the next room; that room was
given up at the next scan, and the escape count it left behind gave up every later room at its first
missed trip, one per scan, each marked explored: the episode ended "all rooms explored" at 47.8 %
coverage with eight rooms behind detected doors never entered.
"""

import numpy as np
import pytest
from helpers import S, cell, parse, region_from, with_distances
from scipy import ndimage

from roomseg_jax.explore.policy import room_policy as pol
from roomseg_jax.explore.run.episode import Episode, left_report
from roomseg_jax.explore.rooms.topology import EXPLORED
from roomseg_jax.explore.types import MapFrame
from roomseg_jax.sim.scene import CELL_M

# three rooms off a corridor; doors 1-3 in the corridor's upper wall
CORRIDOR = """
##################################
#..........#..........#..........#
#..........#..........#..........#
#..........#..........#..........#
#..........#..........#..........#
#..........#..........#..........#
#..........#..........#..........#
###1##########2##########3########
#................................#
#................................#
##################################
"""
ROOM_COLS = [(1, 11), (12, 22), (23, 33)]   # text columns of rooms A, B, C


def _corridor_world():
    """(free, doors, rooms int[H, W] (1-3 a room, 0 elsewhere), known bool[H, W]): what the robot knows
    after driving the corridor: the corridor, each doorway, and of each room the wedge a scan beside
    the door saw at 45 degrees through it."""
    free, doors = parse(CORRIDOR)
    rooms = np.zeros(free.shape, int)
    for i, (c0, c1) in enumerate(ROOM_COLS):
        rooms[S:7 * S, c0 * S:c1 * S] = i + 1
    rooms[~free] = 0
    known = free.copy()
    known[rooms > 0] = False
    rr, cc = np.mgrid[:free.shape[0], :free.shape[1]]
    for name, i in (("1", 1), ("2", 2), ("3", 3)):
        c0 = doors[name].ends[:, 1].min()
        slant = (cc - c0) - (7 * S - rr)            # 0 along the 45-degree line from the door's left jamb
        known |= (rooms == i) & (slant >= 0) & (slant < 12)
    return free, doors, rooms, known


def _explore(boxed_goals: int, rules=pol.PolicyParams(), max_goals: int = 60):
    """Runs RoomPolicy on the corridor world from the corridor's right end, the doors all seen at the
    first scan. The robot is boxed in for the first ``boxed_goals`` goals (it does not move, each goal
    missed); after that it drives to each goal, and a goal in a room shows it whole.
    Returns (policy, last goal, known, rooms, the robot's rooms visited)."""
    free, doors, rooms, known = _corridor_world()
    rc = cell(8, 30)
    policy = pol.RoomPolicy(rc, free.shape, policy_params=rules)
    visited = set()
    new_doors = [doors["1"], doors["2"], doors["3"]]
    goal = None
    for i in range(max_goals):
        kn = known & free
        unknown = free & ~known

        @with_distances
        def recompute(walls, seed_rc=None, kn=kn, unknown=unknown, rc=rc):
            region = region_from(kn, walls, rc if seed_rc is None else seed_rc)
            return region, unknown & ndimage.binary_dilation(region, np.ones((3, 3), bool))

        ctx = pol.ScanContext(free=kn, obstacle=~free, explored=known | ~free, robot_rc=rc, new_doors=new_doors)
        new_doors = []
        region, frontier = recompute(policy.walls(ctx))
        goal = policy.select(ctx, region, frontier, np.where(region | frontier, 1.0, np.inf), recompute)
        if goal.kind == pol.GoalKind.DONE:
            break
        reached = i >= boxed_goals
        if reached:
            rc = np.asarray(goal.target_rc, float)
            room = rooms[int(rc[0]), int(rc[1])]
            if room:
                known |= rooms == room
                visited.add(int(room))
        policy.report(goal, reached)
    return policy, goal, known, rooms, visited


@pytest.mark.parametrize("boxed", [0, 4])
def test_every_room_off_the_corridor_is_visited_or_seen_whole(boxed):
    """Boxed in for the first four goals (two rooms' trips missed), the rooms given up are visited once
    the robot can move; "done" comes only when every room was visited or seen whole."""
    policy, goal, known, rooms, visited = _explore(boxed)
    assert goal.kind == pol.GoalKind.DONE
    for room in (1, 2, 3):
        assert room in visited or known[rooms == room].all(), f"room {room} seen only as a wedge"
    assert policy.rooms_left() == [] and policy.topo.all_explored()


def test_a_robot_that_cannot_reach_the_rooms_ends_saying_which_it_left():
    """Boxed in for good: each room is given up (reopened once, missed again); the episode ends with
    the rooms it left, not "all rooms explored"."""
    policy, goal, known, rooms, visited = _explore(boxed_goals=10 ** 6)
    assert goal.kind == pol.GoalKind.DONE and not visited
    left = policy.rooms_left()
    assert [r["reason"] for r in left] == ["unreachable"] * 3
    assert sorted(r["node"] for r in left) == [1, 2, 3] and all(len(r["doors"]) == 1 for r in left)
    assert all(policy.reopened[n] == policy.policy_params.max_reopen for n in (1, 2, 3))
    ep = Episode(spec=None, slot=0, budget=10 ** 6, selector=policy, explorable=np.ones_like(known))
    assert ep.termination(goal, max_idle=8) == "rooms left"


def test_the_metrics_say_which_rooms_were_left_and_the_area_behind_their_doors():
    free = _corridor_world()[0]
    policy, goal, known, rooms, _ = _explore(boxed_goals=10 ** 6)
    ep = Episode(spec=None, slot=0, budget=10 ** 6, selector=policy, explorable=free)
    left, total = left_report(ep, known | ~free, MapFrame(*free.shape), door_thickness=3)
    assert len(left) == 3
    for room in left:
        seed = policy.topo.graph.nodes[room["node"]]["seed"]
        behind = (rooms == rooms[int(seed[0]), int(seed[1])]) & ~known
        assert room["unobserved_m2"] == pytest.approx(behind.sum() * CELL_M ** 2)
        assert room["reason"] == "unreachable" and len(room["doors"]) == 1
        assert set(room["doors"][0]) == {"door", "ends", "waypoint", "width_m"}
    assert total == pytest.approx(((rooms > 0) & ~known).sum() * CELL_M ** 2)


def test_the_papers_stop_gives_up_the_rooms_but_reports_them():
    """``policy.stop_check=False`` (the paper's stop): no room reopened, the rooms given up reported."""
    policy, goal, *_ = _explore(boxed_goals=10 ** 6, rules=pol.PolicyParams(stop_check=False))
    assert goal.kind == pol.GoalKind.DONE and policy.reopened == {}
    assert [r["reason"] for r in policy.rooms_left()] == ["unreachable"] * 3


# The second case (development office 102, start 0): the start room's door is found only after the
# robot left it for the corridor, so node 0 (the corridor, by its doors) keeps its seed in the start
# room. Judged on the start room's view, the corridor was marked explored with its far end unseen.
SEED_ELSEWHERE = """
###################
#.....#.....#.....#
#.....#.....#.....#
#.....1.....2.....#
#.....#.....#.....#
#.....#.....#.....#
#########0#########
#.................#
#.................#
###################
"""


@pytest.mark.parametrize("anchors", [True, False])
def test_a_room_is_not_judged_on_the_view_from_a_seed_in_another_room(anchors):
    """Start room S (left), corridor C (middle; its top-right corner unseen), room R (right), room T
    (below C). Door 0 (C-T) is found first, door 1 (S-C) after the robot left S, door 2 (C-R) from
    inside R: the robot stands in a node of its own, outside node 0, which is judged as seen from
    outside before an escape is spent on it. On node 0's own anchors (its doors' waypoints in C) the
    corner is left to see: go back; on its seed (in S, seen whole) it was given up."""
    free, doors = parse(SEED_ELSEWHERE)
    corner = np.zeros_like(free)
    corner[S:3 * S, 9 * S:12 * S] = True
    known = free & ~corner
    policy = pol.RoomPolicy(cell(3, 3), free.shape, policy_params=pol.PolicyParams(seen_from_anchors=anchors))

    def select_at(rc, new_doors):
        @with_distances
        def recompute(walls, seed_rc=None):
            region = region_from(known, walls, rc if seed_rc is None else seed_rc)
            return region, corner & free & ndimage.binary_dilation(region, np.ones((3, 3), bool))

        ctx = pol.ScanContext(free=known, obstacle=~free, explored=known | ~free, robot_rc=rc,
                              new_doors=new_doors)
        region, frontier = recompute(policy.walls(ctx))
        return policy.select(ctx, region, frontier, np.where(region | frontier, 1.0, np.inf), recompute)

    # scans 1 and 2 in C (the corner still a frontier goal): door 0 is found, then door 1 cuts S off
    goal = select_at(cell(5, 7), [doors["0"]])
    assert goal.kind == pol.GoalKind.FRONTIER and goal.node == 0
    goal = select_at(cell(5, 7), [doors["1"]])
    assert goal.kind == pol.GoalKind.FRONTIER and policy.topo.current == 0
    seed = policy.topo.graph.nodes[0]["seed"]
    assert not region_from(known, policy.walls(pol.ScanContext(known, ~free, known, seed)), cell(5, 7))[
        int(seed[0]), int(seed[1])]                      # node 0's seed now lies beyond door 1, in S
    goal = select_at(cell(3, 15), [doors["2"]])          # scan 3 in R, through the opening
    if anchors:
        assert goal.kind == pol.GoalKind.ESCAPE and goal.node == 0
    else:
        assert goal.kind != pol.GoalKind.ESCAPE and policy.topo.status(0) == EXPLORED


def test_runner_episodes_write_what_they_left(tmp_path):
    """Through the runner (toy world, gt doors): a complete episode says "all rooms explored" and left
    nothing; one cut short by its step budget lists the rooms it left and the area behind them."""
    import json

    from helpers import STARTS, make_runner
    done = {r["episode"]: r for r in make_runner(tmp_path / "a", starts=STARTS[:1]).run()}[0]
    assert done["termination"] == "all rooms explored"
    assert (done["rooms_left"], done["rooms_left_detail"], done["unobserved_m2_left"]) == (0, [], 0.0)
    short = {r["episode"]: r for r in make_runner(tmp_path / "b", starts=STARTS[:1], budget=40).run()}[0]
    assert short["termination"] == "step budget" and short["rooms_left"] >= 1
    assert short["unobserved_m2_left"] > 0 and all(r["reason"] for r in short["rooms_left_detail"])
    on_disk = json.loads((tmp_path / "b" / "episode_0" / "metrics.json").read_text())
    assert on_disk["rooms_left_detail"] == short["rooms_left_detail"]
