"""The map-wide stop check and a room's mouth goal (issue 40, ``explore/policy/reachable_unknown.py``).

The case behind it: a start room (4.5 x 8 m) whose one exit is a 1.1 m gap at the bottom of its right
wall, onto the dead end of a corridor; the robot, about 1 m from the gap, had scanned from beside it,
so the few frontier cells at the mouth lay in its goal's blacklisted disk. No door, no cluster: the
room closed, the topology held nothing else and the episode ended "all rooms explored" at 2.6 %.
"""

import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.baselines.exploration import WFDSelector
from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.policy import reachable_unknown as ru
from roomseg_jax.explore.policy import room_policy as pol
from roomseg_jax.explore.run.episode import Episode
from roomseg_jax.explore.types import GoalKind, MapFrame, ScanContext

H, W = 190, 140
ROBOT = np.array([150.5, 85.5])       # about 1 m from the gap
KW = dict(inflate_cells=2, sight_cells=20, min_cells=200, range_cells=60.0, n_rays=180)


def sliver_world():
    """(true wall bool[H, W], known free bool[H, W], known obstacle bool[H, W], explored bool[H, W]):
    the start room and its gap seen whole, of the corridor only a sliver of floor past the gap."""
    wall = np.ones((H, W), bool)
    wall[10:170, 10:100] = False            # start room
    wall[10:170, 105:129] = False           # corridor, dead end at row 170
    wall[148:170, 100:105] = False          # the gap beside the end of the room's right wall
    known = np.zeros((H, W), bool)
    known[10:170, 10:100] = True
    known[148:170, 100:105] = True
    known[165:170, 105:108] = True          # the sliver
    obstacle = ndimage.binary_dilation(known, np.ones((3, 3), bool)) & wall
    return wall, known, obstacle, known | obstacle


def test_a_gap_onto_unknown_space_is_a_patch_seen_from_its_mouth():
    _, known, obstacle, explored = sliver_world()
    patches = ru.visible_unknown(explored, obstacle, ROBOT, **KW)
    assert len(patches) == 1
    p = patches[0]
    r, c = p.pose.astype(int)
    assert 148 <= r < 170 and 100 <= c < 105, "the view pose stands in the gap"
    assert known[r, c] and p.visible >= KW["min_cells"] and p.cells >= p.visible
    assert 145 <= p.mouth[0] <= 170 and 103 <= p.mouth[1] <= 110


def test_no_patch_where_no_reachable_pose_sees_enough_unknown():
    wall, known, _, _ = sliver_world()
    known[10:170, 105:129] = True                     # the corridor seen whole, with its walls
    obstacle = ndimage.binary_dilation(known, np.ones((3, 3), bool)) & wall
    seen = known | obstacle
    assert ru.visible_unknown(seen, obstacle, ROBOT, **KW) == []
    small = seen.copy()
    small[120:128, 110:120] = False                   # 80 unknown cells: under the tolerance
    assert ru.visible_unknown(small, obstacle, ROBOT, **KW) == []
    assert ru.visible_unknown(small, obstacle, ROBOT, **dict(KW, min_cells=50)) != []
    # the same pocket sealed by seen walls and no seen floor within sight of a pose: none
    sealed = seen.copy()
    sealed[118:130, 108:122] = False
    walls = obstacle.copy()
    walls[118:130, 108:122] = True
    walls[120:128, 110:120] = False
    assert ru.visible_unknown(sealed, walls, ROBOT, **dict(KW, min_cells=50)) == []


def test_a_hole_in_a_seen_wall_narrower_than_the_robot_hides_no_patch():
    """The building's exterior behind a wall whose depth points left a 3-cell hole: a scan sees
    through it, but nothing the robot could enter; a hole as wide as the robot opens a patch."""
    wall, known, _, _ = sliver_world()
    known[10:170, 105:129] = True
    obstacle = ndimage.binary_dilation(known, np.ones((3, 3), bool)) & wall
    for hole, patch in ((3, False), (12, True)):
        obs = obstacle.copy()
        obs[100:100 + hole, 129] = False                   # the corridor's outer wall, not observed there
        explored = known | obs
        # 60 more columns of never-observed exterior beyond that wall
        explored, obs = np.pad(explored, ((0, 0), (0, 60))), np.pad(obs, ((0, 0), (0, 60)))
        got = ru.visible_unknown(explored, obs, np.array([110.5, 120.5]), **KW)
        assert bool(got) == patch, (hole, got)


def test_a_gap_narrower_than_the_robot_gives_no_pose_beyond_it():
    """Reachable poses need the robot disk to fit (the obstacles grown by the planner's inflation)."""
    free = np.zeros((40, 60), bool)
    free[5:35, 5:25] = True
    free[19:21, 25:30] = True                         # a 2-cell slit
    free[5:35, 30:55] = True
    obstacle = ~free
    reach = ru.reachable_poses(np.ones_like(free), obstacle, (20.5, 10.5), inflate_cells=2)
    assert reach[20, 10] and not reach[20, 40]
    assert ru.reachable_poses(np.ones_like(free), obstacle, (20.5, 40.5), 2)[20, 40]


def _select(rules, blacklist=True):
    _, known, obstacle, explored = sliver_world()
    blocked = fr.wavefront_inputs(known, obstacle, explored, np.zeros_like(known), 1)[1]

    def recompute(walls, seed_rc=None, distances=False):
        s = ROBOT if seed_rc is None else seed_rc
        lab, _ = ndimage.label(known & ~(blocked | walls), np.ones((3, 3), bool))
        region = lab == lab[int(s[0]), int(s[1])]
        front = ~explored & ~(blocked | walls) & fr.dilate_square(region, 1) & ~region
        return (region, front) + ((np.where(region | front, 1.0, np.inf),) if distances else ())

    policy = pol.RoomPolicy(ROBOT, (H, W), policy_params=rules)
    if blacklist:   # the robot scanned from beside the gap: the mouth lies in that goal's disk
        fr.blacklist_disk(policy.blacklist, np.array([158.0, 103.0]), policy.frontier_params.blacklist_radius)
    ctx = ScanContext(free=known, obstacle=obstacle, explored=explored, robot_rc=ROBOT, new_doors=[])
    region, frontier = recompute(policy.walls(ctx))
    assert frontier.any()
    goal = policy.select(ctx, region, frontier, np.where(region | frontier, 1.0, np.inf), recompute)
    return policy, goal


def test_the_sliver_exit_closed_the_room_without_the_check():
    """The rules before issue 40 (both off): "done" with the corridor behind the gap unseen."""
    policy, goal = _select(pol.PolicyParams(stop_map_check=False, mouth_goals=False))
    assert goal.kind == GoalKind.DONE
    ep = Episode(spec=None, slot=0, budget=10 ** 6, selector=policy, explorable=np.ones((H, W), bool))
    assert ep.termination(goal, max_idle=8) == "all rooms explored"


@pytest.mark.parametrize("mouth", [True, False])
def test_the_sliver_exit_is_left_through_the_gap(mouth):
    """With the room's mouth goal (item 2) the room logic itself drives into the gap; without it the
    map-wide check does, as the last fallback (counted)."""
    policy, goal = _select(pol.PolicyParams(mouth_goals=mouth))
    assert goal.kind == GoalKind.FRONTIER
    r, c = np.asarray(goal.target_rc).astype(int)
    assert 148 <= r < 170 and 100 <= c < 105
    assert (policy.stop.mouth_goals, policy.stop.fired) == ((1, 0) if mouth else (0, 1))


def test_a_patch_tried_once_ends_the_episode_saying_what_is_left():
    _, known, obstacle, explored = sliver_world()
    stop = ru.StopCheck((H, W), (H, W), tried_radius=10, **KW)
    assert stop.goal(explored, obstacle, ROBOT) is not None and stop.left == []
    assert stop.goal(explored, obstacle, ROBOT) is None     # nothing new seen from there: not again
    assert len(stop.left) == 1 and stop.fired == 1

    class Sel:
        pass
    sel = Sel()
    sel.stop = stop
    ep = Episode(spec=None, slot=0, budget=10 ** 6, selector=sel, explorable=np.ones((H, W), bool))
    assert ep.termination(pol.Goal(GoalKind.DONE), max_idle=8) == "unexplored space left"
    m = ru.metrics_of(sel, MapFrame(H, W).to_xy)
    assert m["stop_fallbacks"] == 1 and m["unexplored_left_m2"] == pytest.approx(stop.left[0].area_m2, abs=1e-3)
    assert set(m["unexplored_left"][0]) == {"unobserved_m2", "visible_m2", "mouth", "view_pose"}


def test_wfd_says_done_only_when_the_check_agrees():
    _, known, obstacle, explored = sliver_world()
    ctx = ScanContext(free=known, obstacle=obstacle, explored=explored, robot_rc=ROBOT, new_doors=[])
    nothing = np.zeros((H, W), bool)
    dist = np.where(known, 1.0, np.inf)
    # no frontier and no region (no rim goal either): the frontier rules say done
    assert WFDSelector(ROBOT, (H, W)).select(ctx, None, nothing, dist).kind == GoalKind.DONE
    stop = ru.StopCheck((H, W), (H, W), tried_radius=10, **KW)
    goal = WFDSelector(ROBOT, (H, W), stop=stop).select(ctx, None, nothing, dist)
    assert goal.kind == GoalKind.FRONTIER and stop.fired == 1
