"""Start sampling where the robot can drive (issue 19): the passable cells eroded by the robot disk,
the largest part of the map it can move in; an explicit start in a pocket it cannot leave is refused."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.sim import maps_io
from roomseg_jax.sim import starts as st
from roomseg_jax.sim.env import EnvParams, collides
from roomseg_jax.sim.scene import CELL_M, passable


def test_the_robot_radius_is_the_environments():
    assert st.ROBOT_RADIUS_CELLS == pytest.approx(EnvParams().robot_radius_m / CELL_M)


def test_drivable_cells_are_where_the_robot_disk_does_not_collide():
    """At every cell centre of a procedural apartment: drivable <=> ``sim.env.collides`` is False."""
    scene = maps_io.scene_from_spec("procedural:apartment:seed=101", seed=0)
    p = np.asarray(passable(scene))
    fit = st.drivable(p)
    rng = np.random.default_rng(0)
    edge = ndimage.binary_dilation(fit, np.ones((3, 3), bool)) & ~ndimage.binary_erosion(fit, np.ones((3, 3), bool))
    cells = np.argwhere(edge & p)                # the cells where the two could disagree
    cells = cells[rng.choice(len(cells), 400, replace=False)]
    arrays = jax.tree.map(jnp.asarray, scene)
    hit = jax.jit(jax.vmap(lambda rc: collides(arrays, rc, st.ROBOT_RADIUS_CELLS)))(
        jnp.asarray(cells + 0.5, jnp.float32))
    np.testing.assert_array_equal(np.asarray(hit), ~fit[cells[:, 0], cells[:, 1]])


def _two_rooms(gap: int, pocket_rows=(5, 45)):
    """bool[100, 160] passable: a main room (cols 5-110) and, through a gap of ``gap`` cells in the wall
    at cols 110-116, a pocket room (cols 116-140, rows ``pocket_rows``)."""
    p = np.zeros((100, 160), bool)
    p[5:95, 5:110] = True
    p[pocket_rows[0]:pocket_rows[1], 116:140] = True
    p[20:20 + gap, 110:116] = True
    return p


def _old_rule(passable, k, seed, clearance_cells=7.0):
    """The sampler before issue 19: the largest passable component, no robot radius."""
    lab, _ = ndimage.label(passable, structure=np.ones((3, 3), bool))
    big = lab == (np.argmax(np.bincount(lab.ravel())[1:]) + 1)
    ok = big & (ndimage.distance_transform_edt(big) > clearance_cells)
    cells = np.argwhere(ok if ok.any() else big)
    rng = np.random.default_rng(seed)
    pick = cells[rng.choice(len(cells), size=k, replace=len(cells) < k)]
    heading = rng.uniform(-np.pi, np.pi, size=k)
    return np.concatenate([pick + 0.5, heading[:, None]], 1).astype(np.float32)


def test_starts_avoid_a_pocket_past_a_gap_narrower_than_the_robot():
    p = _two_rooms(gap=5, pocket_rows=(5, 95))
    old = _old_rule(p, 64, 0)
    assert (old[:, 1] > 116).any()               # the old rule starts some episodes in the pocket
    new = st.sample_starts(p, 64, 0)
    assert (new[:, 1] < 110).all()
    assert st.drivable(p)[new[:, 0].astype(int), new[:, 1].astype(int)].all()
    keep = old[:, 1] < 110                        # the starts the old rule drew in the main room stay
    np.testing.assert_array_equal(new[keep], old[keep])


def test_starts_are_unchanged_where_the_robot_reaches_everything():
    p = np.asarray(passable(maps_io.scene_from_spec("procedural:office:seed=103", seed=0)))
    for k, seed in ((1, 0), (2, 0), (10, 3)):
        np.testing.assert_array_equal(st.sample_starts(p, k, seed), _old_rule(p, k, seed))


def test_a_start_in_a_pocket_is_refused_one_behind_a_gap_just_the_robots_width_is_not():
    inside = np.array([[25.5, 130.5, 0.0]])
    with pytest.raises(ValueError, match="pocket of .* m2 that the robot .* cannot leave"):
        st.check_start_reach(_two_rooms(gap=5), inside)
    # 8 cells: no cell centre fits the 7.2-cell disk, but the robot squeezes through at 4.0 cells
    assert not st.drivable(_two_rooms(gap=8))[20:28, 110:116].any()
    st.check_start_reach(_two_rooms(gap=8), inside)
    st.check_start_reach(_two_rooms(gap=5), np.array([[50.5, 50.5, 0.0]]))


def test_roomseg_run_refuses_a_start_in_a_pocket(tmp_path, capsys):
    import cv2

    from roomseg_jax import cli
    img = np.where(_two_rooms(gap=5), 255, 0).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "m.png"), img)
    x, y = 130.5 * CELL_M, (100 - 25.5) * CELL_M           # map metres, origin at the lower left
    rc = cli.main(["run", "--map", str(tmp_path / "m.png"), "--start", f"{x},{y}", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "pocket" in err and f"({x:.2f}, {y:.2f}) m" in err, err
    assert not (tmp_path / "o").exists()


def test_spread_starts_cover_the_reachable_space_evenly_and_repeat_with_the_seed():
    """Issue 40's start sweep: farthest-point starts, all where the robot fits in the part it can
    leave (never in the pocket past the 5-cell gap), farther apart than random draws, seeded."""
    p = _two_rooms(gap=5)
    a = st.spread_starts(p, 6, seed=1)
    np.testing.assert_array_equal(a, st.spread_starts(p, 6, seed=1))
    assert not np.array_equal(a, st.spread_starts(p, 6, seed=2))
    rlab, sizes = st.reach_components(p)
    big = int(np.argmax(sizes[1:])) + 1
    fits = st.drivable(p)
    for r, c, _ in a:
        assert fits[int(r), int(c)] and rlab[int(r), int(c)] == big
    gaps = lambda s: min(np.hypot(*(s[i, :2] - s[j, :2])) for i in range(len(s)) for j in range(i))  # noqa: E731
    assert gaps(a) > gaps(st.sample_starts(p, 6, seed=1))
