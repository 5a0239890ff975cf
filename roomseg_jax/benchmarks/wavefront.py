"""bounded_wavefront (region + frontier), 480x480 building maps: ours (jit, vmap) vs a deque BFS and scipy.ndimage.label;
label_components vs scipy.ndimage.label (same flood-fill family, reported without a target).

Timings are the best of a few repeats of each side, interleaved, so that the other jobs sharing
the 2-core machine perturb both sides alike.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.benchmarks._maps import building_map, free_cell
from roomseg_jax.benchmarks.harness import Row, best_time
from roomseg_jax.kernels.wavefront import bounded_wavefront
from roomseg_jax.reference.wavefront import wavefront_bfs, wavefront_label




def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(0)
    H = W = 120 if quick else 480
    batches = (1, 4) if quick else (1, 16)
    B = max(batches)
    occ = np.stack([building_map(rng, H, W) for _ in range(B)])
    free, blocked = ~occ, np.zeros_like(occ)
    unknown = occ & (rng.random(occ.shape) < 0.5)
    seeds = np.stack([free_cell(rng, o) for o in occ]).astype(np.int32)
    fn = jax.jit(jax.vmap(bounded_wavefront))
    bfs_s = best_time(lambda: wavefront_bfs(free[0], blocked[0], unknown[0], seeds[0]), 1)
    rows = []
    for b in batches:
        args = [jnp.asarray(a[:b]) for a in (free, blocked, unknown, seeds)]
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        compile_s = time.perf_counter() - t0
        ours, label = float("inf"), float("inf")
        for _ in range(3 if quick else 5):       # interleaved
            ours = min(ours, best_time(lambda: fn(*args), 3) / b)
            label = min(label, best_time(lambda: [wavefront_label(free[i], blocked[i], unknown[i], seeds[i])
                                                     for i in range(b)], 1) / b)
        name = f"wavefront region+frontier {H}x{W}"
        rows.append(Row(name, b, 1e3 * ours, 1e3 * bfs_s, "Python deque BFS", compile_s, ">= 20x"))
        rows.append(Row(name, b, 1e3 * ours, 1e3 * label, "scipy.ndimage.label (+ frontier)", compile_s, ">= 1x"))
        label_only = min(best_time(lambda: [__import__("scipy.ndimage").ndimage.label(free[i], np.ones((3, 3)))
                                               for i in range(b)], 3) / b for _ in range(2))
        rows.append(Row(name, b, 1e3 * ours, 1e3 * label_only, "scipy.ndimage.label alone", compile_s, ">= 1x"))
    return rows + label_rows(quick)


def label_rows(quick: bool = False) -> list[Row]:
    """label_components (8-connected) on the same maps vs scipy.ndimage.label (no target in the issue)."""
    from scipy import ndimage

    from roomseg_jax.kernels.labels import label_components
    rng = np.random.default_rng(1)
    H = W = 120 if quick else 480
    B = 4 if quick else 16
    free = ~np.stack([building_map(rng, H, W) for _ in range(B)])
    fn = jax.jit(jax.vmap(label_components))
    rows = []
    for b in (1, B):
        x = jnp.asarray(free[:b])
        t0 = time.perf_counter()
        jax.block_until_ready(fn(x))
        compile_s = time.perf_counter() - t0
        ours = best_time(lambda: fn(x), 3) / b
        ref = best_time(lambda: [ndimage.label(free[i], np.ones((3, 3))) for i in range(b)], 3) / b
        rows.append(Row(f"label_components 8-conn {H}x{W}", b, 1e3 * ours, 1e3 * ref, "scipy.ndimage.label", compile_s, ""))
    return rows
