"""planner: inflate, short_term_goal, steer_action against NumPy references; a small navigation run."""

from __future__ import annotations

import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from roomseg_jax.kernels import geodesic_distance, inflate, short_term_goal, steer_action
from roomseg_jax.kernels.planner import FORWARD, STOP, TURN_LEFT, TURN_RIGHT, TURN_THRESHOLD_RAD
from roomseg_jax.reference import planner as ref
from roomseg_jax.reference.distance import building_map, random_free_cell

SHAPE = (64, 64)


@pytest.fixture(scope="module")
def goal_fn():
    return jax.jit(jax.vmap(lambda d, p: short_term_goal(d, p, 5)))


@pytest.fixture(scope="module")
def steer_fn():
    return jax.jit(jax.vmap(lambda p, t: steer_action(p, t, TURN_THRESHOLD_RAD)))


@pytest.mark.parametrize("radius", [0.0, 1.0, 2.5, 3.6])
def test_inflate_matches_binary_dilation(rng, radius):
    maps = np.stack([building_map(rng, SHAPE) for _ in range(3)])
    out = np.asarray(jax.jit(jax.vmap(lambda m: inflate(m, radius)))(jnp.asarray(maps)))
    for b in range(3):
        np.testing.assert_array_equal(out[b], ref.inflate(maps[b], radius))
        np.testing.assert_array_equal(out[b], np.asarray(inflate(jnp.asarray(maps[b]), radius)))


def _fields(rng, n):
    """n distance fields to random goals on random maps, with random poses on free cells."""
    trav, goals, poses = [], [], []
    for _ in range(n):
        occ = building_map(rng, SHAPE)
        goal = np.zeros(SHAPE, bool)
        goal[random_free_cell(rng, occ)] = True
        trav.append(~occ)
        goals.append(goal)
        r, c = random_free_cell(rng, occ) if rng.random() < 0.8 else (rng.integers(64), rng.integers(64))
        poses.append([r + rng.random(), c + rng.random(), rng.uniform(-np.pi, np.pi)])
    dists = _batched_distance(jnp.asarray(np.stack(trav)), jnp.asarray(np.stack(goals)))
    return np.asarray(dists), np.asarray(poses, np.float32)


_batched_distance = jax.jit(jax.vmap(geodesic_distance))
_single_goal = jax.jit(short_term_goal, static_argnums=2)


def test_short_term_goal_matches_reference(goal_fn, rng):
    dists, poses = _fields(rng, 12)
    poses[0, :2] = [0.2, 63.7]             # a corner: the window is clipped to the map
    out = np.asarray(goal_fn(jnp.asarray(dists), jnp.asarray(poses)))
    assert np.isfinite(out).all()
    for b in range(len(dists)):
        np.testing.assert_allclose(out[b], ref.short_term_goal(dists[b], poses[b], 5), atol=1e-5)
        np.testing.assert_array_equal(out[b], np.asarray(_single_goal(jnp.asarray(dists[b]), jnp.asarray(poses[b]), 5)))


def test_short_term_goal_progresses_toward_goal(goal_fn, rng):
    dists, poses = _fields(rng, 8)
    out = np.asarray(goal_fn(jnp.asarray(dists), jnp.asarray(poses)))
    for b in range(len(dists)):
        r, c = np.floor(poses[b, :2]).astype(int)
        here = dists[b][r, c]
        there = dists[b][tuple(np.floor(out[b]).astype(int))]
        if np.isfinite(here):
            assert there <= here
            if here > 6:     # a free 5-cell window gets at least a few cells closer
                assert there < here - 1


def test_short_term_goal_does_not_cross_a_thin_wall():
    trav = np.ones((40, 40), bool)
    trav[20, :36] = False                   # a one-cell wall, open at the far right
    goal = np.zeros_like(trav)
    goal[22, 5] = True                      # just behind the wall
    dist = geodesic_distance(jnp.asarray(trav), jnp.asarray(goal))
    target = np.asarray(short_term_goal(dist, jnp.array([18.5, 5.5, 0.0]), 5))
    assert target[0] < 20                   # stays on the robot's side of the wall
    assert target[1] > 5.5                  # and heads for the opening


def test_short_term_goal_without_a_way_returns_the_robot():
    dist = jnp.full((16, 16), jnp.inf)
    pose = jnp.array([3.2, 7.9, 1.0])
    np.testing.assert_array_equal(np.asarray(short_term_goal(dist, pose, 5)), np.float32([3.2, 7.9]))


def test_steer_matches_reference(steer_fn, rng):
    n = 400
    poses = np.c_[rng.uniform(0, 50, (n, 2)), rng.uniform(-4, 4, n)].astype(np.float32)
    targets = (poses[:, :2] + rng.normal(0, 5, (n, 2))).astype(np.float32)
    targets[:10] = poses[:10, :2] + 0.2     # within the stop radius
    out = np.asarray(steer_fn(jnp.asarray(poses), jnp.asarray(targets)))
    for b in range(n):
        expected = ref.steer_action(poses[b], targets[b], TURN_THRESHOLD_RAD)
        err = math.remainder(math.atan2(*(targets[b] - poses[b, :2])) - poses[b, 2], 2 * math.pi)
        if min(abs(abs(err) - TURN_THRESHOLD_RAD), abs(err), abs(abs(err) - math.pi)) < 1e-4:
            continue                        # float32 vs float64 on a decision boundary
        assert out[b] == expected, (b, poses[b], targets[b])
    assert set(np.unique(out)) <= {FORWARD, TURN_LEFT, TURN_RIGHT, STOP}


def test_steer_conventions():
    def act(heading, target):
        return int(steer_action(jnp.array([10.0, 10.0, heading]), jnp.asarray(target, jnp.float32), TURN_THRESHOLD_RAD))
    assert act(0.0, [10.0, 20.0]) == FORWARD          # heading 0 looks along +col
    assert act(0.0, [20.0, 10.0]) == TURN_RIGHT       # +row needs the heading to grow
    assert act(0.0, [0.0, 10.0]) == TURN_LEFT         # -row: heading must decrease
    assert act(math.radians(10), [10.0, 20.0]) == FORWARD
    assert act(math.radians(20), [10.0, 20.0]) == TURN_LEFT
    assert act(3.1, [10.0, 0.0]) == FORWARD           # wraps around pi
    assert act(0.0, [10.2, 10.1]) == STOP
    assert int(steer_action(jnp.array([jnp.nan, 1.0, 0.0]), jnp.array([3.0, 4.0]), 0.2)) == STOP


def test_compile_once(rng):
    def plan(trav, goal, pose):
        dist = geodesic_distance(~inflate(~trav, 2.0), goal)
        target = short_term_goal(dist, pose, 5)
        return steer_action(pose, target, TURN_THRESHOLD_RAD)

    fn = jax.jit(chex.assert_max_traces(plan, n=1))
    for _ in range(3):
        occ = building_map(rng, SHAPE)
        goal = np.zeros(SHAPE, bool)
        goal[random_free_cell(rng, occ)] = True
        r, c = random_free_cell(rng, occ)
        a = int(fn(jnp.asarray(~occ), jnp.asarray(goal), jnp.array([r + 0.5, c + 0.5, 0.0])))
        assert a in (FORWARD, TURN_LEFT, TURN_RIGHT, STOP)


def _two_rooms():
    occ = np.zeros((64, 64), bool)
    occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
    occ[:, 31:33] = True
    occ[40:52, 31:33] = False              # a 12-cell (60 cm) door
    occ[10:20, 10:18] = True                # furniture
    return occ


def test_navigates_through_a_door():
    """Inflate, distance, short-term goal, steer; 5-cell forward steps, 30-degree turns."""
    occ = _two_rooms()
    goal = np.zeros_like(occ)
    goal[12, 50] = True
    dist = geodesic_distance(~inflate(jnp.asarray(occ), 3.0), jnp.asarray(goal))
    step = jax.jit(lambda p: steer_action(p, short_term_goal(dist, p, 5), TURN_THRESHOLD_RAD))
    pose = np.array([8.5, 5.5, 0.0], np.float32)
    for _ in range(200):
        a = int(step(jnp.asarray(pose)))
        if a == FORWARD:
            new = pose[:2] + 5.0 * np.array([math.sin(pose[2]), math.cos(pose[2])])
            samples = [pose[:2] + t * (new - pose[:2]) for t in np.linspace(0, 1, 11)]
            assert not any(occ[int(s[0]), int(s[1])] for s in samples), "walked into an obstacle"
            pose[:2] = new
        elif a in (TURN_LEFT, TURN_RIGHT):
            pose[2] += math.radians(30) * (-1 if a == TURN_LEFT else 1)
        if math.hypot(pose[0] - 12.5, pose[1] - 50.5) < 5:
            break
    assert math.hypot(pose[0] - 12.5, pose[1] - 50.5) < 5


@pytest.mark.parametrize("call, match", [
    (lambda: inflate(jnp.ones((4, 4), jnp.float32), 2.0), "bool"),
    (lambda: inflate(jnp.ones((2, 4, 4), bool), 2.0), "2-D"),
    (lambda: inflate(jnp.ones((4, 4), bool), -1.0), ">= 0"),
    (lambda: short_term_goal(jnp.zeros((8, 8)), jnp.zeros(2), 5), r"shape \(3,\)"),
    (lambda: short_term_goal(jnp.zeros((8, 8), bool), jnp.zeros(3), 5), "float"),
    (lambda: short_term_goal(jnp.zeros((8, 8)), jnp.zeros(3), 2.5), "int"),
    (lambda: jax.jit(short_term_goal)(jnp.zeros((8, 8)), jnp.zeros(3), 5), "static"),
    (lambda: steer_action(jnp.zeros((2, 3)), jnp.zeros(2), 0.2), r"shape \(3,\)"),
    (lambda: steer_action(jnp.zeros(3), jnp.zeros(3), 0.2), r"shape \(2,\)"),
])
def test_bad_input(call, match):
    with pytest.raises((TypeError, ValueError), match=match):
        call()
