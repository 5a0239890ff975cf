"""raycast, 360 rays x 120 cells on 480x480 maps: ours (jit, vmap over maps) vs the original's cv2.line walk."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.benchmarks._maps import building_map, free_cell
from roomseg_jax.benchmarks.harness import Row, time_host, time_jax
from roomseg_jax.kernels.raycast import _raycast
from roomseg_jax.reference.raycast import raycast_cv2_walk

MAX_RANGE = 120.0


def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(0)
    H = W = 120 if quick else 480
    batches = (1, 4) if quick else (1, 16)
    angles = np.deg2rad(np.arange(360)).astype(np.float32)
    occ = np.stack([building_map(rng, H, W) for _ in range(max(batches))])
    origins = np.stack([free_cell(rng, o) + 0.5 for o in occ]).astype(np.float32)
    ref_s = time_host(lambda: [raycast_cv2_walk(occ[b], origins[b], angles, MAX_RANGE) for b in range(2)], reps=1) / 2
    fn = jax.jit(jax.vmap(lambda o, p: _raycast(o, p, jnp.asarray(angles), MAX_RANGE)))
    rows = []
    for B in batches:
        args = (jnp.asarray(occ[:B]), jnp.asarray(origins[:B]))
        compile_s, ours_s = time_jax(fn, *args, reps=5 if quick else 20)
        rows.append(Row(f"raycast {H}x{W}, 360 rays x {MAX_RANGE:.0f} cells", B, 1e3 * ours_s / B, 1e3 * ref_s,
                        "cv2.line per ray + walk (original)", compile_s, ">= 50x"))
    return rows
