"""A room's last look (``explore/policy/views.py``): the rays' counts against a ray-by-ray reference, the
targets, and the view goal for a pocket behind a slit narrower than the robot (issue 19)."""

import math

import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.explore.policy import views

RANGE, RAYS = 20.0, 90


def _reference_counts(blocked, target, view_cells, range_cells, n_rays, step=0.5):
    """Ray by ray, sample by sample: the distinct target cells each view's rays pass before a block."""
    h, w = target.shape
    out = []
    for r0, c0 in view_cells:
        seen = set()
        for i in range(n_rays):
            a = i * 2.0 * math.pi / n_rays
            for k in range(1, int(range_cells / step) + 1):
                r = r0 + math.floor(0.5 + math.sin(a) * k * step)
                c = c0 + math.floor(0.5 + math.cos(a) * k * step)
                if not (0 <= r < h and 0 <= c < w) or blocked[r, c]:
                    break
                if target[r, c]:
                    seen.add((r, c))
        out.append(len(seen))
    return np.array(out)


@pytest.mark.parametrize("density", [0.02, 0.1])
def test_counts_match_a_ray_by_ray_reference(density):
    rng = np.random.default_rng()   # fresh inputs each run
    blocked = rng.random((48, 56)) < density
    target = rng.random((48, 56)) < 0.4
    view_cells = np.stack([rng.integers(0, 48, 70), rng.integers(0, 56, 70)], 1)   # > one chunk of 64
    got = views.visible_counts(blocked, target, view_cells, RANGE, RAYS)
    np.testing.assert_array_equal(got, _reference_counts(blocked, target, view_cells, RANGE, RAYS))


def test_an_open_floor_is_seen_out_to_the_range_and_a_wall_hides_what_lies_behind_it():
    shape = (80, 80)
    target = np.ones(shape, bool)
    blocked = np.zeros(shape, bool)
    n = views.visible_counts(blocked, target, np.array([[40, 40]]), RANGE, 360)[0]
    disk = math.pi * (RANGE + 0.5) ** 2          # the cells a ray reaches into, out to the range
    assert abs(n - disk) < 0.03 * disk
    blocked[:, 45] = True                    # a wall 5 cells east of the view
    behind = np.zeros(shape, bool)
    behind[:, 46:] = True
    assert views.visible_counts(blocked, behind, np.array([[40, 40]]), RANGE, 360)[0] == 0
    assert views.visible_counts(blocked, ~behind, np.array([[40, 40]]), RANGE, 360)[0] > 0


def test_no_views_or_no_targets_count_nothing():
    blocked = np.zeros((10, 10), bool)
    assert views.visible_counts(blocked, blocked, np.zeros((0, 2), int), RANGE, RAYS).shape == (0,)
    assert views.visible_counts(blocked, blocked, np.array([[5, 5]]), RANGE, RAYS).tolist() == [0]


def _slit_room(slit: int = 3):
    """A 40 x 70-cell room, all seen; in its east part a pocket of unseen floor (rows 10-30, cols
    52-68, 357 cells) walled off by a furniture block (col 50-51) with a ``slit``-cell opening at rows
    18..; an unseen furniture inside (rows 3-7, cols 20-30: obstacle all round it). Returns blocked,
    explored, the room's region (seen free west of the block, grown obstacles kept out)."""
    shape = (40, 70)
    blocked = np.zeros(shape, bool)
    blocked[[0, -1], :] = blocked[:, [0, -1]] = True
    blocked[9, 50:] = blocked[31, 50:] = True       # the pocket's walls
    blocked[9:32, 50:52] = True                     # the block in front of it ...
    blocked[18:18 + slit, 50:52] = False            # ... with a slit
    blocked[2:9, 19:32] = True
    blocked[3:8, 20:31] = False                     # furniture, its inside never seen
    explored = np.ones(shape, bool)
    explored[10:31, 52:69] = False                  # the pocket
    explored[3:8, 20:31] = False
    region = explored & ~ndimage.binary_dilation(blocked, np.ones((3, 3), bool))
    return blocked, explored, region


def test_targets_are_unseen_pockets_beside_seen_floor_not_the_inside_of_furniture():
    blocked, explored, region = _slit_room()
    target, win = views.unseen_targets(region, blocked, explored, min_cells=50, pad=40)
    full = np.zeros(blocked.shape, bool)
    full[win] = target
    assert full[10:31, 52:69].all()                 # the pocket, through its slit
    assert not full[3:8, 20:31].any()               # furniture: no seen floor borders it
    assert not views.unseen_targets(region, blocked, explored, min_cells=400, pad=40)[0].any()


def _goal(blocked, explored, region, robot=(35.5, 5.5), **kw):
    args = dict(min_cells=100, range_cells=40.0, n_rays=180, spacing=2, pad=40, near_share=0.8)
    return views.view_goal(region, blocked, explored, region, np.array(robot), **(args | kw))


def test_the_view_goal_looks_into_a_pocket_through_a_slit_narrower_than_the_robot():
    blocked, explored, region = _slit_room(slit=3)
    got = _goal(blocked, explored, region)
    assert got is not None
    rc, gain = got
    r, c = int(rc[0]), int(rc[1])
    assert region[r, c] and gain >= 100
    pocket = ~explored & ~blocked
    pocket[3:8, 20:31] = False
    assert views.visible_counts(blocked, pocket, np.array([[r, c]]), 40.0, 180)[0] == gain
    assert 15 <= r <= 24                            # in line with the slit, not beside it


def test_no_view_goal_when_nothing_can_be_seen_or_too_little():
    blocked, explored, region = _slit_room(slit=0)   # the block is whole: nothing seen through it
    assert _goal(blocked, explored, region) is None
    blocked, explored, region = _slit_room(slit=3)
    assert _goal(blocked, explored, region, min_cells=400) is None   # more than the pocket holds
    assert _goal(blocked, explored, region, range_cells=5.0) is None  # no region cell within range


def test_the_nearest_of_the_nearly_best_views_is_chosen():
    blocked, explored, region = _slit_room(slit=3)
    best = _goal(blocked, explored, region, near_share=1.0)
    near = _goal(blocked, explored, region, near_share=0.5)
    robot = np.array([35.5, 5.5])
    assert near[1] >= 0.5 * best[1]
    assert np.hypot(*(near[0] - robot)) <= np.hypot(*(best[0] - robot))


def test_a_large_room_is_searched_coarse_then_fine_around_the_best_cell():
    """Over ``max_views`` lattice cells the coarse lattice's best cell is refined on the fine one:
    the slit is still found, the gain no more than the full search's."""
    blocked, explored, region = _slit_room(slit=3)
    full = _goal(blocked, explored, region)
    few = _goal(blocked, explored, region, max_views=16)
    assert few is not None and 100 <= few[1] <= full[1] / 0.8
    r, c = (few[0] - 0.5).astype(int)
    assert region[r, c] and 15 <= r <= 24


def _edge_room(slit: int = 3):
    """The slit room with 4 unseen rows below its south wall, at the map's edge, and a 3-cell gap in
    that wall at cols 27-34: the unseen strip (280 cells) borders floor seen through the gap."""
    blocked, explored, region = _slit_room(slit=slit)
    pad = lambda a, v: np.pad(a, ((0, 4), (0, 0)), constant_values=v)   # noqa: E731
    blocked, explored, region = pad(blocked, False), pad(explored, False), pad(region, False)
    blocked[39, 27:35] = False                      # the gap
    return blocked, explored, region


def test_an_unseen_strip_at_the_maps_edge_is_a_pocket_unless_padded_beyond_it():
    """Unknown beyond the map's edge is not known to be open: a strip there, seen through a gap,
    counts like any pocket of its size; padded with unknown cells (as a batch pads its maps) it
    would join them and be too large, so the policy crops to its map (next test)."""
    blocked, explored, region = _edge_room()
    pad = lambda a: np.pad(a, ((0, 37), (0, 29)), constant_values=False)   # noqa: E731
    for arrays, strip in (((blocked, explored, region), True), ((pad(blocked), pad(explored), pad(region)), False)):
        target, win = views.unseen_targets(arrays[2], arrays[0], arrays[1], min_cells=50, pad=40, max_cells=2000)
        full = np.zeros(arrays[0].shape, bool)
        full[win] = target
        assert full[40:44, :70].all() if strip else not full[40:44, :70].any()
        assert full[10:31, 52:69].all()            # the pocket behind the slit either way


def test_the_policys_view_goal_is_the_same_on_its_map_padded_with_unknown_cells():
    """The strip at the map's edge is the only pocket in view (the slit closed): the policy that
    crops to its map (``extent``) finds the same view on the padded grid; one that does not, none."""
    from roomseg_jax.explore.policy import room_policy as pol
    blocked, explored, region = _edge_room(slit=0)
    pad = lambda a: np.pad(a, ((0, 37), (0, 29)), constant_values=False)   # noqa: E731
    rules = pol.PolicyParams(view_min_cells=50)
    robot = np.array([30.5, 30.5])
    walls = np.zeros_like(blocked)
    plain = pol.RoomPolicy(robot, blocked.shape, policy_params=rules, view_range_cells=40.0)
    padded = pol.RoomPolicy(robot, pad(blocked).shape, policy_params=rules, view_range_cells=40.0, extent=blocked.shape)
    got = plain._view_goal(blocked, walls, explored, region, robot)
    assert got is not None
    np.testing.assert_array_equal(got, padded._view_goal(pad(blocked), pad(walls), pad(explored), pad(region), robot))
    blind = pol.RoomPolicy(robot, pad(blocked).shape, policy_params=rules, view_range_cells=40.0)
    assert blind._view_goal(pad(blocked), pad(walls), pad(explored), pad(region), robot) is None
