"""raycast: parity with an exact DDA walk, diagonal walls, border, vmap, compile once, bad input."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from roomseg_jax.kernels.raycast import _raycast, raycast
from roomseg_jax.reference.raycast import raycast_cv2_walk, raycast_dda

ANGLES = np.linspace(0, 2 * np.pi, 360, endpoint=False).astype(np.float32)


def random_map(rng, H=96, W=112, density=0.04):
    occ = rng.random((H, W)) < density
    for _ in range(6):                                   # a few wall segments
        r, c = rng.integers(0, H), rng.integers(0, W)
        if rng.random() < 0.5:
            occ[r, c:c + rng.integers(5, 40)] = True
        else:
            occ[r:r + rng.integers(5, 40), c] = True
    return occ


def free_origin(rng, occ):
    free = np.argwhere(~occ)
    r, c = free[rng.integers(len(free))]
    return np.array([r + rng.random(), c + rng.random()], np.float32)


def test_parity_with_exact_traversal(rng):
    within, exact, total = 0, 0, 0
    for _ in range(6):
        occ = random_map(rng)
        origin = free_origin(rng, occ)
        got = np.asarray(raycast(jnp.asarray(occ), jnp.asarray(origin), jnp.asarray(ANGLES), 60.0))
        ref = raycast_dda(occ, origin, ANGLES, 60.0)
        within += int(np.sum(np.abs(got - ref) <= 1.0))
        exact += int(np.sum(np.abs(got - ref) <= 1e-3))
        total += len(ANGLES)
        assert np.all(np.isfinite(got)) and np.all((got >= 0) & (got <= 60.0))
    assert within / total >= 0.99
    assert exact / total >= 0.97                          # only corner ties may differ


def test_never_slips_through_a_diagonal_wall():
    H = W = 64
    occ = np.eye(H, W, dtype=bool)                        # one-cell wall on the main diagonal
    for s in np.linspace(0.0, 1.0, 11):
        origin = np.array([40.0 + s, 20.0 + s], np.float32)   # below the diagonal, on and off corners
        for a in (-np.pi / 4, -np.pi / 4 + 1e-6, -np.pi / 4 - 1e-6, -np.pi / 4 + 0.3, -np.pi / 4 - 0.3):
            d = float(raycast(jnp.asarray(occ), jnp.asarray(origin), jnp.asarray([a], jnp.float32), 100.0)[0])
            # the wall line r = c is (r - c) / sqrt(2) away perpendicular; the ray must stop there (+ a cell)
            perp = (origin[0] - origin[1]) / np.sqrt(2) / np.cos(a + np.pi / 4)
            assert d <= perp + 1.5, (origin, a, d, perp)


def test_border_counts_as_hit_and_max_range_where_nothing():
    occ = jnp.zeros((50, 80), bool)
    origin = jnp.array([25.5, 10.5])
    d = np.asarray(raycast(occ, origin, jnp.array([0.0, np.pi, np.pi / 2, -np.pi / 2]), 200.0))
    np.testing.assert_allclose(d, [69.5, 10.5, 24.5, 25.5], atol=1e-4)
    d = np.asarray(raycast(occ, origin, jnp.array([0.0, np.pi]), 30.0))
    np.testing.assert_allclose(d, [30.0, 10.5], atol=1e-4)


def test_obstacle_distance_and_origin_on_obstacle():
    occ = np.zeros((20, 20), bool)
    occ[5, 15] = True
    d = raycast(jnp.asarray(occ), jnp.array([5.5, 5.5]), jnp.array([0.0]), 50.0)
    assert abs(float(d[0]) - 9.5) < 1e-5
    d = raycast(jnp.asarray(occ), jnp.array([5.5, 15.2]), jnp.asarray(ANGLES), 50.0)
    assert float(jnp.max(d)) == 0.0


def test_vmap_equals_loop_and_compiles_once(rng):
    B = 4
    occ = np.stack([random_map(rng, 64, 64) for _ in range(B)])
    origins = np.stack([free_origin(rng, o) for o in occ])
    batched = jax.jit(jax.vmap(lambda o, p: _raycast(o, p, jnp.asarray(ANGLES), 40.0)))(jnp.asarray(occ), jnp.asarray(origins))
    one = jax.jit(chex.assert_max_traces(lambda o, p: _raycast(o, p, jnp.asarray(ANGLES), 40.0), n=1))
    for b in range(B):
        np.testing.assert_array_equal(np.asarray(one(jnp.asarray(occ[b]), jnp.asarray(origins[b]))), np.asarray(batched[b]))


def test_traced_origin_outside_the_map_or_bad_angle_returns_zero():
    occ = jnp.zeros((10, 10), bool)
    f = jax.jit(lambda p, a: raycast(occ, p, a, 5.0))
    np.testing.assert_array_equal(np.asarray(f(jnp.array([-3.0, 4.0]), jnp.array([0.0, 1.0]))), [0.0, 0.0])
    np.testing.assert_array_equal(np.asarray(f(jnp.array([5.5, 5.5]), jnp.array([np.nan, np.inf, 0.0]))), [0.0, 0.0, 4.5])


def test_bad_input_raises_clear_errors():
    occ, org, ang = jnp.zeros((10, 10), bool), jnp.array([5.0, 5.0]), jnp.zeros(3)
    with pytest.raises(ValueError, match="outside the 10x10 map"):
        raycast(occ, jnp.array([10.0, 5.0]), ang, 5.0)
    with pytest.raises(ValueError, match="outside"):
        raycast(occ, jnp.array([np.nan, 5.0]), ang, 5.0)
    with pytest.raises(ValueError, match="one map"):
        raycast(jnp.zeros((2, 10, 10), bool), org, ang, 5.0)
    with pytest.raises(TypeError, match="must be bool"):
        raycast(jnp.zeros((10, 10)), org, ang, 5.0)
    with pytest.raises(ValueError, match="origin must be"):
        raycast(occ, jnp.zeros(3), ang, 5.0)
    with pytest.raises(ValueError, match="angles must be"):
        raycast(occ, org, jnp.zeros((2, 2)), 5.0)
    with pytest.raises(ValueError, match="angles must be finite"):
        raycast(occ, org, jnp.array([0.0, np.nan]), 5.0)
    with pytest.raises(ValueError, match="max_range"):
        raycast(occ, org, ang, -1.0)
    with pytest.raises(TypeError, match="static"):
        jax.jit(lambda m: raycast(occ, org, ang, m))(5.0)


def test_cv2_speed_reference_agrees_roughly(rng):
    occ = random_map(rng, density=0.0)                   # walls only: single cells are where 8-connected lines differ most
    origin = np.floor(free_origin(rng, occ)) + 0.5
    got = np.asarray(raycast(jnp.asarray(occ), jnp.asarray(origin), jnp.asarray(ANGLES), 40.0))
    ref = raycast_cv2_walk(occ | _border(occ.shape), origin, ANGLES, 40.0)
    assert np.mean(np.abs(got - ref) <= 2.0) >= 0.85     # whole-pixel lines: a rough agreement only


def _border(shape):
    b = np.zeros(shape, bool)
    b[0, :] = b[-1, :] = b[:, 0] = b[:, -1] = True
    return b


def test_benchmark_quick_runs():
    from roomseg_jax.benchmarks import raycast as bench
    rows = bench.run(quick=True)
    assert rows and all(r.ours_ms > 0 and r.ref_ms > 0 for r in rows)
