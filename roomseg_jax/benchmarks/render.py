"""render_rgbd, RGB + depth + surface id at 128x128: ours (jit; lax.map and vmap over a batch of
poses) vs the naive NumPy per-pixel ray march (roomseg_jax.reference.render), per frame, same run.

Scene: a procedural cluttered apartment (seed 0, clutter 0.5); poses at random free cells.
"""

from __future__ import annotations

import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.benchmarks.harness import Row, best_time, time_jax
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.kernels.render import render_batch, render_rgbd
from roomseg_jax.reference.render import render_depth_surface
from roomseg_jax.sim.generator import generate
from roomseg_jax.sim.scene import passable


def _poses(scene, n: int, rng) -> np.ndarray:
    free = np.argwhere(np.asarray(passable(scene)))
    rc = free[rng.integers(len(free), size=n)] + rng.random((n, 2))
    return np.concatenate([rc, rng.uniform(-np.pi, np.pi, (n, 1))], 1).astype(np.float32)


def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(0)
    size = 64 if quick else 128
    B = 8 if quick else 64
    cam = CameraIntrinsics(width=size, height=size)
    scene = generate(0, "apartment", 0.5)
    arrays = jax.tree.map(jnp.asarray, scene.render_arrays())
    poses = jnp.asarray(_poses(scene, B, rng))
    a = jax.tree.map(np.asarray, scene.render_arrays())
    n_ref = 1 if quick else 2
    t0 = time.perf_counter()
    for p in np.asarray(poses[:n_ref]):
        render_depth_surface(a.top_m, a.bottom_m, a.surface, a.floor_surface, a.band_m, a.band_surface,
                             float(a.ceiling_m), p, cam)
    ref_ms = (time.perf_counter() - t0) / n_ref * 1e3
    mapped = jax.jit(lambda p: render_batch(arrays, p, cam))
    vmapped = jax.jit(jax.vmap(lambda p: render_rgbd(arrays, p, cam)))
    rows = []
    for name, fn in (("render_batch: lax.map", mapped), ("vmap", vmapped)):
        first, _ = time_jax(fn, poses, reps=1)
        per_call = best_time(lambda: fn(poses), reps=3 if quick else 7)   # best of: the machine is shared
        c0 = time.process_time()                           # process CPU: less sensitive to a loaded machine
        for _ in range(3):
            jax.block_until_ready(fn(poses))
        cpu = (time.process_time() - c0) / 3
        print(f"[render] {name}: best wall {per_call / B * 1e3:.2f} ms/frame ({B / per_call:.0f} frames/s), "
              f"process CPU ~{cpu / B * 1e3:.2f} ms/frame; load average {os.getloadavg()[0]:.1f}")
        rows.append(Row(name=f"render_rgbd {size}x{size} RGB+depth+surface ({name})", batch=B,
                        ours_ms=per_call / B * 1e3, ref_ms=ref_ms,
                        reference="NumPy per-pixel ray march (dz 4 mm), depth+surface only",
                        compile_s=first - per_call, target=">= 1,000 frames/s (<= 1 ms/frame)"))
    return rows
