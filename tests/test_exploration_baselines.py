"""WFD / FFD goal selectors on hand-made frontiers (the explorer's GoalSelector protocol)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("roomseg_jax.explore.policy.room_policy", reason="the explorer's goal-selection protocol is not merged yet")

from roomseg_jax.baselines.exploration import FFDSelector, WFDSelector, make_selector  # noqa: E402
from roomseg_jax.explore.types import GoalKind, ScanContext  # noqa: E402

SHAPE = (80, 120)
ROBOT = np.array([40.0, 10.0])


def _ctx(explored):
    free = explored.copy()
    return ScanContext(free=free, obstacle=np.zeros(SHAPE, bool), explored=explored, robot_rc=ROBOT)


def _frontier(*segments):
    """Frontier cells along vertical segments (col, row0, row1)."""
    f = np.zeros(SHAPE, bool)
    for c, r0, r1 in segments:
        f[r0:r1, c] = True
    return f


def _dist(robot=ROBOT):
    rr, cc = np.mgrid[:SHAPE[0], :SHAPE[1]]
    return np.hypot(rr + 0.5 - robot[0], cc + 0.5 - robot[1]).astype(np.float32)


NEAR_SMALL = (30, 32, 50)  # 18 cells, about 20 cells away
FAR_LARGE = (100, 5, 75)   # 70 cells, about 90 cells away


def test_wfd_has_no_virtual_walls():
    sel = WFDSelector(ROBOT, SHAPE)
    assert not sel.walls(_ctx(np.ones(SHAPE, bool))).any()


def test_wfd_ranking_nearest_vs_cost():
    f, d = _frontier(NEAR_SMALL, FAR_LARGE), _dist()
    ctx = _ctx(np.ones(SHAPE, bool))
    near = WFDSelector(ROBOT, SHAPE, rank="nearest").select(ctx, None, f, d)
    cost = WFDSelector(ROBOT, SHAPE, rank="cost").select(ctx, None, f, d)
    assert near.kind == cost.kind == GoalKind.FRONTIER
    assert int(near.target_rc[1]) == 30  # distance only: the near cluster
    assert int(cost.target_rc[1]) == 100  # 1.0 x 90 - 2.0 x 70 < 1.0 x 20 - 2.0 x 18: the large one


def test_wfd_blacklists_tried_goals_then_is_done():
    f, d = _frontier(NEAR_SMALL, FAR_LARGE), _dist()
    ctx = _ctx(np.ones(SHAPE, bool))
    sel = WFDSelector(ROBOT, SHAPE, rank="nearest")
    cols = [sel.select(ctx, None, f, d) for _ in range(12)]
    assert int(cols[0].target_rc[1]) == 30
    assert cols[-1].kind == GoalKind.DONE  # every cluster blacklisted piece by piece
    assert {int(g.target_rc[1]) for g in cols if g.kind == GoalKind.FRONTIER} == {30, 100}



def _ctx_at(robot_rc):
    explored = np.ones(SHAPE, bool)
    return ScanContext(free=explored, obstacle=np.zeros(SHAPE, bool), explored=explored,
                       robot_rc=np.asarray(robot_rc, np.float64))


def test_wfd_blacklists_only_failed_or_unobservable_goals():
    sel = WFDSelector(ROBOT, SHAPE, rank="nearest")
    both = _frontier(NEAR_SMALL, FAR_LARGE)
    g1 = sel.select(_ctx_at(ROBOT), None, both, _dist())
    assert int(g1.target_rc[1]) == 30 and not sel.blacklist.any()
    # the robot reached the goal and its frontier is gone: nothing is blacklisted, the far cluster is next
    g2 = sel.select(_ctx_at(g1.target_rc), None, _frontier(FAR_LARGE), _dist(g1.target_rc))
    assert int(g2.target_rc[1]) == 100 and not sel.blacklist.any()
    # reached again, but the frontier there is still open (it cannot be observed): that spot is dropped
    d = _dist(g2.target_rc)
    g3 = sel.select(_ctx_at(g2.target_rc), None, both, d)
    assert sel.blacklist[int(g2.target_rc[0]), int(g2.target_rc[1])]
    assert g3.kind == GoalKind.FRONTIER and not (abs(g3.target_rc - g2.target_rc) <= 10).all()
    # the robot got no closer to it (same distance field): that goal is blacklisted at the next scan
    g4 = sel.select(_ctx_at(g2.target_rc), None, both, d)
    assert sel.blacklist[int(g3.target_rc[0]), int(g3.target_rc[1])]
    # a far goal the robot is making progress to is pursued, not blacklisted
    sel2 = WFDSelector(ROBOT, SHAPE, rank="nearest")
    far = _frontier(FAR_LARGE)
    a = sel2.select(_ctx_at(ROBOT), None, far, _dist())
    halfway = (ROBOT + a.target_rc) / 2
    b = sel2.select(_ctx_at(halfway), None, far, _dist(halfway))
    assert not sel2.blacklist.any() and abs(b.target_rc - a.target_rc).max() <= 10
    assert g4.kind == GoalKind.FRONTIER

def test_wfd_keeps_a_missed_rim_goal_while_it_progresses():
    """A goal outside the known region (a rim goal: the field is infinite there) is judged one step
    beyond the region, as it was ranked: progress keeps it off the blacklist."""
    sel = WFDSelector(ROBOT, SHAPE, rank="nearest")
    region = np.zeros(SHAPE, bool)
    region[:, :60] = True
    sel.last_goal, sel.last_goal_dist = np.array([40.5, 60.5]), 50.0
    d = np.where(region, _dist(np.array([40.0, 40.0])), np.inf)
    sel.select(_ctx_at([40.0, 40.0]), region, _frontier(FAR_LARGE) & region, d)
    assert not sel.blacklist[40, 60]
    sel.last_goal, sel.last_goal_dist = np.array([40.5, 60.5]), 20.0   # no nearer than when chosen
    sel.select(_ctx_at([40.0, 40.0]), region, _frontier(FAR_LARGE) & region, d)
    assert sel.blacklist[40, 60]


def test_ffd_prefers_the_latest_scan():
    f, d = _frontier(NEAR_SMALL, FAR_LARGE), _dist()
    sel = FFDSelector(ROBOT, SHAPE, rank="nearest")
    first = np.zeros(SHAPE, bool)
    first[:, :40] = True  # the first scan saw the left part, next to the near cluster
    assert int(sel.select(_ctx(first), None, f, d).target_rc[1]) == 30
    second = first.copy()
    second[:, 90:100] = True  # the second scan only saw cells next to the far cluster
    g = sel.select(_ctx(second), None, f, d)
    assert int(g.target_rc[1]) == 100  # FFD: the latest scan's frontier, although the near one is closer
    wfd = WFDSelector(ROBOT, SHAPE, rank="nearest").select(_ctx(second), None, f, d)
    assert int(wfd.target_rc[1]) == 30


def test_ffd_falls_back_on_its_frontier_database():
    f, d = _frontier(NEAR_SMALL), _dist()
    sel = FFDSelector(ROBOT, SHAPE)
    seen = np.zeros(SHAPE, bool)
    seen[:, :40] = True
    sel.select(_ctx(seen), None, np.zeros(SHAPE, bool), d)  # first scan: no frontier
    g = sel.select(_ctx(seen), None, f, d)  # nothing new observed: the older frontier is used
    assert g.kind == GoalKind.FRONTIER and int(g.target_rc[1]) == 30


def test_no_frontier_is_done_and_bad_names_are_refused():
    assert WFDSelector(ROBOT, SHAPE).select(_ctx(np.ones(SHAPE, bool)), None, np.zeros(SHAPE, bool), _dist()).kind \
        == GoalKind.DONE
    with pytest.raises(ValueError, match="rank"):
        WFDSelector(ROBOT, SHAPE, rank="random")
    with pytest.raises(ValueError, match="unknown exploration baseline"):
        make_selector("rrt", ROBOT, SHAPE)


def test_labels_of_a_frontier_explorer():
    free = np.zeros(SHAPE, bool)
    free[5:30, 5:50], free[40:70, 60:110] = True, True
    lab = WFDSelector(ROBOT, SHAPE).labels(dict(free=free))
    assert lab.dtype == np.int32 and set(np.unique(lab)) == {0, 1, 2} and not lab[~free].any()
    lab_v = WFDSelector(ROBOT, SHAPE, segmenter="voronoi").labels(dict(free=free))
    assert not lab_v[~free].any() and lab_v.max() >= 2
    with pytest.raises(ValueError, match="unknown segmentation method"):
        WFDSelector(ROBOT, SHAPE, segmenter="magic")


# ---- WFD / FFD through the batch runner on the explorer's toy world (perfect ray sensing) ----

@pytest.fixture(scope="module")
def toy_runs(tmp_path_factory):
    """One run per baseline on the toy floor plan (the runner's own tests cover ours): only the selector changes."""
    import helpers as tr  # the explorer's toy world
    from roomseg_jax.explore.run import runner as rn
    out = {}
    for method in ("wfd", "ffd"):
        d = tmp_path_factory.mktemp(method)
        runner = tr.make_runner(d, starts=tr.STARTS[:2])
        runner.selector_factory = lambda spec, shape, m=method, cfg=runner.config: make_selector(
            m, spec.start[:2], shape, cfg.frontier)
        out[method] = (d, runner.run())
        assert isinstance(runner, rn.BatchRunner)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("method", ["wfd", "ffd"])
def test_baseline_explores_the_toy_world(method, toy_runs):
    d, res = toy_runs[method]
    assert len(res) == 2
    for r in res:
        assert r["coverage_ratio"] >= 0.9, r
        assert r["termination"] != "stuck", r
        labels = np.load(d / f"episode_{r['episode']}" / "labels.npy")
        assert labels.dtype == np.int32 and labels.max() >= 1

