"""geodesic_distance: parity with scikit-fmm, exact reachability, bounds, batching, bad input."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.kernels import geodesic_distance
from roomseg_jax.reference.distance import (CHAMFER_OVERESTIMATE, building_map, chamfer_distance,
                                            fmm_distance, random_free_cell)

SHAPE = (128, 128)
BATCH = 4


def _maps(rng, n, shape=SHAPE, n_sources=1):
    """n random building maps with n_sources free source cells each: (traversable, sources)."""
    trav, src = [], []
    for _ in range(n):
        occ = building_map(rng, shape)
        s = np.zeros(shape, bool)
        for _ in range(n_sources):
            s[random_free_cell(rng, occ)] = True
        trav.append(~occ)
        src.append(s)
    return np.stack(trav), np.stack(src)


def _reachable(trav, src):
    """bool[H, W]: cells 4-connected through traversable cells to a source."""
    labels, _ = ndimage.label(trav)
    ids = np.unique(labels[src & trav])
    return np.isin(labels, ids[ids > 0])


@pytest.fixture(scope="module")
def batched():
    return jax.jit(jax.vmap(geodesic_distance))


@pytest.fixture(scope="module")
def single():
    return jax.jit(geodesic_distance)


def _mean_rel_error(d, ref, src):
    m = np.isfinite(ref) & (ref > 10) & ~src
    return float(np.mean(np.abs(d[m] - ref[m]) / ref[m]))


@pytest.mark.parametrize("n_sources", [1, 3])
def test_parity_with_scikit_fmm_and_exact_inf(batched, rng, n_sources):
    trav, src = _maps(rng, BATCH, n_sources=n_sources)
    out = np.asarray(batched(jnp.asarray(trav), jnp.asarray(src)))
    for b in range(BATCH):
        ref = fmm_distance(trav[b], src[b])
        assert _mean_rel_error(out[b], ref, src[b]) <= 0.03
        reach = _reachable(trav[b], src[b])
        np.testing.assert_array_equal(np.isfinite(out[b]), reach)   # inf exactly where unreachable
        assert np.all(out[b][src[b]] == 0.0)
    assert not np.isnan(out).any()


def test_between_chamfer_bounds(batched, rng):
    """8-neighbour shortest paths bound the eikonal distance from above and (/1.0824) below."""
    trav, src = _maps(rng, BATCH)
    out = np.asarray(batched(jnp.asarray(trav), jnp.asarray(src)))
    for b in range(BATCH):
        ref = chamfer_distance(trav[b], src[b])
        fin = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(out[b]), fin)
        assert np.all(out[b][fin] <= ref[fin] + 0.05)
        assert np.all(out[b][fin] >= ref[fin] / CHAMFER_OVERESTIMATE - 0.05)
        # and it is much closer to the Euclidean-accurate reference than the 8-neighbour count is
        fmm = fmm_distance(trav[b], src[b])
        assert _mean_rel_error(out[b], fmm, src[b]) < 0.5 * _mean_rel_error(ref, fmm, src[b])


def test_open_map_is_euclidean(single):
    shape = (96, 96)
    src = np.zeros(shape, bool)
    src[30, 40] = True
    out = np.asarray(single(jnp.ones(shape, bool), jnp.asarray(src)))
    rr, cc = np.mgrid[:96, :96]
    euclid = np.hypot(rr - 30, cc - 40)
    far = euclid > 10
    rel = np.abs(out[far] - euclid[far]) / euclid[far]
    assert rel.mean() < 0.01 and rel.max() < 0.03
    assert np.abs(out - euclid).max() < 0.5


def _serpentine(kind):
    """Maps whose shortest paths turn through many doorways (each turn may cost a sweep round)."""
    if kind == "rooms":       # 9 rooms in a row, doors alternately at the top and the bottom
        occ = np.zeros((64, 200), bool)
        occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
        for k, c in enumerate(range(22, 198, 22)):
            occ[:, c:c + 2] = True
            door = slice(3, 12) if k % 2 == 0 else slice(52, 61)
            occ[door, c:c + 2] = False
    else:                     # a snake: 8 corridors joined alternately at the left and right ends
        occ = np.zeros((136, 96), bool)
        occ[:2], occ[-2:], occ[:, :2], occ[:, -2:] = True, True, True, True
        for k, r in enumerate(range(16, 134, 16)):
            occ[r:r + 2] = True
            if k % 2 == 0:
                occ[r:r + 2, 84:94] = False
            else:
                occ[r:r + 2, 2:12] = False
    src = np.zeros(occ.shape, bool)
    src[6, 6] = True
    return ~occ, src


@pytest.mark.parametrize("kind", ["rooms", "snake"])
def test_serpentine_converges(kind):
    trav, src = _serpentine(kind)
    out = np.asarray(geodesic_distance(jnp.asarray(trav), jnp.asarray(src)))
    ref = fmm_distance(trav, src)
    np.testing.assert_array_equal(np.isfinite(out), np.isfinite(ref))
    assert _mean_rel_error(out, ref, src) < 0.01
    far = np.isfinite(ref) & (ref > 0.9 * ref[np.isfinite(ref)].max())   # the last room
    assert np.max(np.abs(out[far] - ref[far]) / ref[far]) < 0.02
    # a cap too small to follow every turn leaves the far end unreached: the cap is what limits
    capped = np.asarray(geodesic_distance(jnp.asarray(trav), jnp.asarray(src), max_rounds=1))
    assert np.isinf(capped[far]).any()


def test_vmap_equals_loop_bit_for_bit(batched, single, rng):
    trav, src = _maps(rng, BATCH)
    out = np.asarray(batched(jnp.asarray(trav), jnp.asarray(src)))
    for b in range(BATCH):
        np.testing.assert_array_equal(out[b], np.asarray(single(jnp.asarray(trav[b]), jnp.asarray(src[b]))))


def test_vmap_with_shared_map(single, rng):
    trav, src = _maps(rng, 1, n_sources=1)
    _, more = _maps(rng, 3)
    srcs = np.concatenate([src, more & trav])
    out = np.asarray(jax.vmap(geodesic_distance, in_axes=(None, 0))(jnp.asarray(trav[0]), jnp.asarray(srcs)))
    for b in range(len(srcs)):
        np.testing.assert_array_equal(out[b], np.asarray(single(jnp.asarray(trav[0]), jnp.asarray(srcs[b]))))


def test_nested_vmap_equals_loop(single, rng):
    trav, src = _maps(rng, 4, shape=(40, 40))
    nested = jax.jit(jax.vmap(jax.vmap(geodesic_distance)))
    out = np.asarray(nested(jnp.asarray(trav.reshape(2, 2, 40, 40)), jnp.asarray(src.reshape(2, 2, 40, 40))))
    for b in range(4):
        np.testing.assert_array_equal(out.reshape(4, 40, 40)[b],
                                      np.asarray(geodesic_distance(jnp.asarray(trav[b]), jnp.asarray(src[b]))))


def test_compiles_once(rng):
    def batch_fn(trav, src):
        return jax.vmap(geodesic_distance)(trav, src)

    fn = jax.jit(chex.assert_max_traces(batch_fn, n=1))
    for _ in range(3):
        trav, src = _maps(rng, 2, shape=(48, 48))
        out = fn(jnp.asarray(trav), jnp.asarray(src))
        assert not np.isnan(np.asarray(out)).any()


def test_no_source_and_blocked_source_give_inf(single):
    trav = np.ones((32, 32), bool)
    trav[10] = False
    none = np.zeros((32, 32), bool)
    assert np.all(np.isinf(np.asarray(single(jnp.asarray(trav), jnp.asarray(none)))))
    on_wall = none.copy()
    on_wall[10, 5] = True   # sources on non-traversable cells are ignored
    assert np.all(np.isinf(np.asarray(single(jnp.asarray(trav), jnp.asarray(on_wall)))))
    blocked = np.zeros((32, 32), bool)
    assert np.all(np.isinf(np.asarray(single(jnp.asarray(blocked), jnp.asarray(on_wall)))))


def test_corner_touching_obstacles_do_not_leak(single):
    trav = np.ones((9, 9), bool)
    trav[4, :5] = False            # a wall ...
    trav[:4, 4] = False            # ... closing the top-left pocket
    trav[4, 4] = True              # except one cell: only a diagonal squeeze past (3,4)/(4,3)
    trav[3, 4] = False
    trav[4, 3] = False
    src = np.zeros((9, 9), bool)
    src[8, 8] = True
    out = np.asarray(single(jnp.asarray(trav), jnp.asarray(src)))
    assert np.all(np.isinf(out[:4, :4]))     # (3, 3) touches (4, 4) only at a corner
    assert np.isfinite(out[4, 4])


@pytest.mark.parametrize("shape, source", [((1, 9), (0, 8)), ((9, 1), (8, 0)), ((1, 9), (0, 0)), ((9, 1), (0, 0))])
def test_every_sweep_direction_runs(shape, source):
    """A source at either end of a corridor: only one of the four sweeps can move it."""
    src = np.zeros(shape, bool)
    src[source] = True
    out = np.asarray(geodesic_distance(jnp.ones(shape, bool), jnp.asarray(src))).ravel()
    np.testing.assert_allclose(out, np.abs(np.arange(9.0) - sum(source)))


def test_tiny_maps():
    one = jnp.ones((1, 1), bool)
    assert float(geodesic_distance(one, one)[0, 0]) == 0.0
    row = np.zeros((1, 7), bool)
    row[0, 0] = True
    np.testing.assert_allclose(np.asarray(geodesic_distance(jnp.ones((1, 7), bool), jnp.asarray(row))),
                               np.arange(7.0)[None])


@pytest.mark.parametrize("trav, src, err, match", [
    (np.ones((2, 8, 8), bool), np.ones((2, 8, 8), bool), ValueError, "2-D"),
    (np.ones(8, bool), np.ones(8, bool), ValueError, "2-D"),
    (np.ones((8, 8), np.float32), np.ones((8, 8), bool), TypeError, "traversable must be bool"),
    (np.ones((8, 8), bool), np.ones((8, 8), np.int32), TypeError, "sources must be bool"),
    (np.ones((8, 8), bool), np.ones((8, 9), bool), ValueError, "same shape"),
    (np.ones((0, 8), bool), np.ones((0, 8), bool), ValueError, "empty"),
    ([[True]], np.ones((1, 1), bool), TypeError, "must be an array"),
])
def test_bad_input(trav, src, err, match):
    with pytest.raises(err, match=match):
        geodesic_distance(trav if isinstance(trav, list) else jnp.asarray(trav), jnp.asarray(src))


def test_bad_max_rounds():
    with pytest.raises(ValueError, match="max_rounds"):
        geodesic_distance(jnp.ones((4, 4), bool), jnp.ones((4, 4), bool), max_rounds=0)
