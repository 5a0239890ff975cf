"""door_candidates: jambs of a doorway, parity with the NumPy/DDA reference, free disk, vmap, compile once."""

from __future__ import annotations

import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from roomseg_jax.kernels.door_candidates import door_candidates
from roomseg_jax.reference.door_candidates import door_candidates as door_candidates_ref


def two_rooms(door_rows=(36, 52)):
    """A 90 x 160 free area: a wall at col 80 (2 thick) with a door between door_rows."""
    free = np.ones((90, 160), bool)
    free[:2], free[-2:], free[:, :2], free[:, -2:] = False, False, False, False
    free[:, 80:82] = False
    free[door_rows[0]:door_rows[1], 80:82] = True
    return free


@pytest.fixture(scope="module")
def detect():
    return jax.jit(lambda f, o: door_candidates(f, o, free_radius=10))


def test_doorway_jambs_are_the_candidates(detect):
    free = two_rooms()
    pts, valid = (np.asarray(a) for a in detect(jnp.asarray(free), jnp.array([44.5, 50.5])))
    assert valid.sum() >= 2
    jambs = np.array([[36.0, 80.0], [52.0, 80.0]])
    d = np.linalg.norm(pts[valid][:, None, :] - jambs[None], axis=-1)
    assert d.min(axis=1).max() <= 2.0                 # every candidate sits at a jamb
    assert (d.min(axis=0) <= 2.0).all()               # both jambs found


def test_parity_with_reference(rng):
    detect = jax.jit(functools.partial(door_candidates, max_range=60, gap=8, free_radius=5))
    agree, n = 0, 0
    for _ in range(3):
        free = rng.random((100, 120)) > 0.03
        free[rng.integers(0, 100), :] = False
        free[:, rng.integers(0, 120)] = False
        origin = np.array([rng.uniform(20, 80), rng.uniform(20, 100)], np.float32)
        pts, valid = (np.asarray(a) for a in detect(jnp.asarray(free), jnp.asarray(origin)))
        rpts, rvalid = door_candidates_ref(free, origin, max_range=60, gap=8, free_radius=5)
        agree += int((valid == rvalid).sum())
        n += len(valid)
        both = valid & rvalid
        assert both.sum() > 0 and np.abs(pts[both] - rpts[both]).max() <= 1.0
    assert agree / n >= 0.98


def test_free_disk_around_the_robot():
    detect = jax.jit(functools.partial(door_candidates, free_radius=10, gap=3))
    free = np.zeros((60, 60), bool)                   # nothing known: only the disk is free
    pts, valid = detect(jnp.asarray(free), jnp.array([30.5, 30.5]))
    assert not np.asarray(valid).any()
    free[30, 30:] = True                              # one free corridor out of the disk
    _, valid = detect(jnp.asarray(free), jnp.array([30.5, 30.5]))
    idx = np.flatnonzero(np.asarray(valid))           # only the rays that run down the corridor are long
    assert len(idx) >= 2 and np.all((idx <= 3) | (idx >= 356))
    free[28:33, 30:] = True
    _, valid = detect(jnp.asarray(free), jnp.array([30.5, 30.5]))
    assert np.asarray(valid).any()


def test_vmap_over_maps_and_poses_equals_loop_and_compiles_once(rng):
    maps = np.stack([two_rooms((30 + 5 * b, 46 + 5 * b)) for b in range(3)])
    origins = np.array([[44.5, 50.5], [20.5, 120.5], [60.5, 30.5]], np.float32)
    bp, bv = jax.jit(jax.vmap(door_candidates))(jnp.asarray(maps), jnp.asarray(origins))
    one = jax.jit(chex.assert_max_traces(lambda f, o: door_candidates(f, o), n=1))   # a fresh function: its own trace count
    for b in range(3):
        p, v = one(jnp.asarray(maps[b]), jnp.asarray(origins[b]))
        np.testing.assert_array_equal(np.asarray(p), np.asarray(bp[b]))
        np.testing.assert_array_equal(np.asarray(v), np.asarray(bv[b]))
        assert np.isfinite(np.asarray(p)).all()


def test_bad_input_raises_clear_errors():
    free = jnp.ones((20, 20), bool)
    with pytest.raises(ValueError, match="outside the 20x20 map"):
        door_candidates(free, jnp.array([25.0, 3.0]))
    with pytest.raises(ValueError, match="free must be bool"):
        door_candidates(free.astype(jnp.float32), jnp.array([5.0, 3.0]))
    with pytest.raises(ValueError, match="origin must be"):
        door_candidates(free, jnp.array([5.0, 3.0, 0.0]))
    with pytest.raises(ValueError, match="n_rays"):
        door_candidates(free, jnp.array([5.0, 3.0]), n_rays=1)
    with pytest.raises(ValueError, match="max_range"):
        door_candidates(free, jnp.array([5.0, 3.0]), max_range=0)
