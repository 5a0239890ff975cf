"""Benchmark: geodesic_distance (jit(vmap)) against scikit-fmm, same maps, same run.

480x480 building maps (walls, doors, clutter; one source each) at batch 1 and 16; per-map times.
The accuracy of the same run (mean relative error against scikit-fmm, cells > 10 from the source)
is printed to stderr.  ``quick``: 96x96 maps, batch 1 and 4.
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.benchmarks.harness import Row, time_host, time_jax
from roomseg_jax.kernels import geodesic_distance
from roomseg_jax.reference.distance import building_map, fmm_distance, random_free_cell


def _maps(rng, n, shape):
    trav, src = [], []
    for _ in range(n):
        occ = building_map(rng, shape)
        s = np.zeros(shape, bool)
        s[random_free_cell(rng, occ)] = True
        trav.append(~occ)
        src.append(s)
    return np.stack(trav), np.stack(src)


def run(quick: bool = False) -> list[Row]:
    shape = (96, 96) if quick else (480, 480)
    batches = (1, 4) if quick else (1, 16)
    rng = np.random.default_rng(0)
    trav, src = _maps(rng, max(batches), shape)
    fn = jax.jit(jax.vmap(geodesic_distance))
    rows = []
    for batch in batches:
        t_j, s_j = jnp.asarray(trav[:batch]), jnp.asarray(src[:batch])
        compile_s, ours_s = time_jax(fn, t_j, s_j, reps=3 if quick else 5)
        ref_s = time_host(lambda: [fmm_distance(trav[b], src[b]) for b in range(batch)], reps=1 if quick else 2)
        rows.append(Row(name=f"geodesic_distance {shape[0]}x{shape[1]}", batch=batch,
                        ours_ms=1e3 * ours_s / batch, ref_ms=1e3 * ref_s / batch,
                        reference="scikit-fmm", compile_s=compile_s,
                        target=">= 5x (aim 10x) at batch 16"))
    out = np.asarray(fn(jnp.asarray(trav), jnp.asarray(src)))
    errs = []
    for b in range(len(trav)):
        ref = fmm_distance(trav[b], src[b])
        m = np.isfinite(ref) & (ref > 10)
        errs.append(np.abs(out[b][m] - ref[m]) / ref[m])
    print(f"[geodesic] mean relative error vs scikit-fmm: {100 * np.mean(np.concatenate(errs)):.2f}% "
          f"(target <= 3%)", file=sys.stderr)
    return rows
