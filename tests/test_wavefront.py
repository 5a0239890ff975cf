"""bounded_wavefront: parity with a deque BFS and scipy.ndimage.label, door walls, seeds, vmap, compile once."""

from __future__ import annotations

import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from roomseg_jax.kernels import bitgrid as bg
from roomseg_jax.kernels.wavefront import bounded_wavefront
from roomseg_jax.reference.wavefront import wavefront_bfs, wavefront_label

H, W = 72, 100          # W not a multiple of 32: padding bits are exercised


def random_case(rng, density=0.35):
    """Random clutter (many small components, diagonal-only contacts), blocked strokes, unknown cells."""
    occ = rng.random((H, W)) < density
    blocked = np.zeros((H, W), bool)
    for _ in range(3):
        r, c = rng.integers(0, H), rng.integers(0, W)
        blocked[r:r + 3, c:c + rng.integers(5, 30)] = True
    unknown = occ & (rng.random((H, W)) < 0.5)
    free = ~occ
    seed = np.argwhere(free & ~blocked)[rng.integers((free & ~blocked).sum())].astype(np.int32)
    return free, blocked, unknown, seed


@pytest.fixture(scope="module")
def wave():
    return jax.jit(bounded_wavefront)


@pytest.mark.parametrize("density", [0.2, 0.4, 0.55])
def test_parity_with_bfs_and_label(wave, rng, density):
    for _ in range(4):
        free, blocked, unknown, seed = random_case(rng, density)
        region, frontier = (np.asarray(a) for a in wave(*(jnp.asarray(a) for a in (free, blocked, unknown, seed))))
        ref_r, ref_f = wavefront_bfs(free, blocked, unknown, seed)
        np.testing.assert_array_equal(region, ref_r)
        np.testing.assert_array_equal(frontier, ref_f)
        lab_r, lab_f = wavefront_label(free, blocked, unknown, seed)
        np.testing.assert_array_equal(region, lab_r)
        np.testing.assert_array_equal(frontier, lab_f)


def test_long_winding_corridor(wave):
    """A serpentine: many turns, long runs across word boundaries; the far end must be reached."""
    free = np.zeros((H, W), bool)
    for i, r in enumerate(range(1, H - 1, 4)):
        free[r, 1:W - 1] = True
        c = W - 2 if i % 2 == 0 else 1
        free[r:r + 4, c] = True
    free[H - 2:, :] = False
    ref, _ = wavefront_bfs(free, np.zeros_like(free), np.zeros_like(free), np.array([1, 1]))
    region, _ = wave(jnp.asarray(free), jnp.zeros((H, W), bool), jnp.zeros((H, W), bool), jnp.array([1, 1]))
    np.testing.assert_array_equal(np.asarray(region), ref)
    assert ref.sum() > 0.2 * H * W


def test_door_wall_bounds_the_room(wave):
    free = np.ones((40, 64), bool)
    free[:, 30:32] = False                       # a wall ...
    free[18:24, 30:32] = True                    # ... with a door
    blocked = np.zeros_like(free)
    blocked[18:24, 29:33] = True                 # the door's virtual wall
    unknown = np.zeros_like(free)
    unknown[0, :] = True                         # top row unknown (and not free)
    free[0, :] = False
    region, frontier = (np.asarray(a) for a in wave(jnp.asarray(free), jnp.asarray(blocked), jnp.asarray(unknown), jnp.array([10, 5])))
    assert region[1:, :30].sum() == 39 * 30 - 6 and not region[:, 30:].any()   # all but the door-wall cells
    assert frontier[0, :31].all() and not frontier[0, 31:].any()   # col 30: diagonal neighbour of (1, 29)
    region2, _ = wave(jnp.asarray(free), jnp.zeros_like(jnp.asarray(blocked)), jnp.asarray(unknown), jnp.array([10, 5]))
    assert np.asarray(region2)[10, 50]           # without the door wall the wave leaks through


def test_seed_on_a_non_free_cell():
    free = np.zeros((8, 40), bool)
    free[:, 20:] = True
    seed = jnp.array([3, 19])                    # on the obstacle next to the free area
    args = (jnp.asarray(free), jnp.zeros((8, 40), bool), jnp.zeros((8, 40), bool), seed)
    region, _ = jax.jit(bounded_wavefront)(*args)
    region = np.asarray(region)
    assert region[3, 19] and region[:, 20:].all() and region.sum() == 1 + free.sum()
    region, frontier = jax.jit(functools.partial(bounded_wavefront, include_seed=False))(*args)
    assert not np.asarray(region).any() and not np.asarray(frontier).any()
    ref, _ = wavefront_bfs(free, np.zeros_like(free), np.zeros_like(free), np.array([3, 19]), include_seed=False)
    assert not ref.any()


def test_traced_seed_off_the_map_gives_empty_result():
    free = jnp.ones((8, 8), bool)
    f = jax.jit(lambda s: bounded_wavefront(free, ~free, ~free, s))
    region, frontier = f(jnp.array([8, 2]))
    assert not np.asarray(region).any() and not np.asarray(frontier).any()


def test_vmap_equals_loop_and_compiles_once(rng):
    cases = [random_case(rng) for _ in range(4)]
    stacked = [jnp.asarray(np.stack(x)) for x in zip(*cases)]
    br, bf = jax.jit(jax.vmap(bounded_wavefront))(*stacked)
    one = jax.jit(chex.assert_max_traces(lambda *a: bounded_wavefront(*a), n=1))   # a fresh function: its own trace count
    for b, case in enumerate(cases):
        r, f = one(*(jnp.asarray(a) for a in case))
        np.testing.assert_array_equal(np.asarray(r), np.asarray(br[b]))
        np.testing.assert_array_equal(np.asarray(f), np.asarray(bf[b]))


def test_bad_input_raises_clear_errors():
    g = jnp.zeros((8, 8), bool)
    with pytest.raises(ValueError, match="outside the 8x8 map"):
        bounded_wavefront(g, g, g, jnp.array([8, 0]))
    with pytest.raises(ValueError, match="outside"):
        bounded_wavefront(g, g, g, jnp.array([0, -1]))
    with pytest.raises(ValueError, match="seed must be int"):
        bounded_wavefront(g, g, g, jnp.array([1.0, 2.0]))
    with pytest.raises(TypeError, match="free must be bool"):
        bounded_wavefront(g.astype(jnp.int32), g, g, jnp.array([1, 2]))
    with pytest.raises(ValueError, match="one map"):
        bounded_wavefront(g[None], g, g, jnp.array([1, 2]))
    with pytest.raises(ValueError, match="shapes differ"):
        bounded_wavefront(g, g[:7], g, jnp.array([1, 2]))


def test_bitgrid_pack_roundtrip_and_fill_rows(rng):
    grid = rng.random((5, 70)) < 0.5
    np.testing.assert_array_equal(np.asarray(bg.unpack(bg.pack(jnp.asarray(grid)), 70)), grid)
    passable = rng.random((5, 70)) < 0.7
    seed = passable & (rng.random((5, 70)) < 0.05)
    got = np.asarray(bg.unpack(bg.fill_rows(bg.pack(jnp.asarray(seed)), bg.pack(jnp.asarray(passable))), 70))
    ref = np.zeros_like(seed)
    for r in range(5):                                # cells in a passable run that holds a seed
        c = 0
        while c < 70:
            if not passable[r, c]:
                c += 1
                continue
            e = c
            while e < 70 and passable[r, e]:
                e += 1
            ref[r, c:e] = seed[r, c:e].any()
            c = e
    np.testing.assert_array_equal(got, ref)


@pytest.mark.data
def test_real_map_region_matches_label(ipa_maps_dir, rng):
    """Wavefront on a real furnished map, with a door-like blocked stroke, equals the scipy component."""
    import cv2
    gray = cv2.imread(str(ipa_maps_dir / "lab_ipa_furnitures.png"), cv2.IMREAD_GRAYSCALE)
    free = gray >= 250
    blocked = np.zeros_like(free)
    blocked[:, free.shape[1] // 2: free.shape[1] // 2 + 3] = True
    unknown = ~free & (gray > 150)
    wave = jax.jit(bounded_wavefront)
    for _ in range(3):
        cells = np.argwhere(free & ~blocked)
        seed = cells[rng.integers(len(cells))].astype(np.int32)
        region, frontier = wave(*(jnp.asarray(a) for a in (free, blocked, unknown, seed)))
        ref_r, ref_f = wavefront_label(free, blocked, unknown, seed)
        np.testing.assert_array_equal(np.asarray(region), ref_r)
        np.testing.assert_array_equal(np.asarray(frontier), ref_f)


def test_benchmark_quick_runs():
    from roomseg_jax.benchmarks import wavefront as bench
    rows = bench.run(quick=True)
    assert rows and all(r.ours_ms > 0 and r.ref_ms > 0 for r in rows)
