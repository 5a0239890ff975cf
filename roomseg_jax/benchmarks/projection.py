"""project_depth, 128x128 depth frames into 480x480 maps: ours (jit, vmap) vs the NumPy reference, per frame.

Depth frames: a floor and a wall facing the camera at a random distance (1-5 m), random poses.
Ours runs with the map buffers donated (as inside a jitted environment step that owns its
state); a second row shows it without donation (a fresh 480x480x3 map is copied per frame).
References: the NumPy reference of the same contract (points + carving), and the original's
counts-only map builder (Neural-SLAM style, no carving) for scale.
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.benchmarks.harness import Row, best_time
from roomseg_jax.kernels import projection as P
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.reference import projection as R


def wall_frames(rng, cam: CameraIntrinsics, n: int) -> np.ndarray:
    y = cam.row_tangents()[:, None] * np.ones((1, cam.width), np.float32)
    with np.errstate(divide="ignore"):
        floor = np.where(y < 0, cam.height_m / -y, np.inf)
    walls = rng.uniform(1.0, 5.0, n)
    return np.stack([np.minimum(floor, w) for w in walls]).astype(np.float32)




def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(0)
    cam = CameraIntrinsics(width=128, height=128)
    H = W = 160 if quick else 480
    batches = (1, 4) if quick else (1, 32)
    B = max(batches)
    depth = wall_frames(rng, cam, B)
    poses = np.stack([rng.uniform(70, H - 70, B), rng.uniform(70, W - 70, B), rng.uniform(-np.pi, np.pi, B)], 1).astype(np.float32)
    hits, seen = np.zeros((H, W, 3), np.float32), np.zeros((H, W), bool)
    ref_s = min(best_time(lambda: [R.project_depth(hits, seen, depth[i], poses[i], cam) for i in range(min(4, B))], 1) / min(4, B) for _ in range(3))
    counts_s = min(best_time(lambda: [R.project_depth_counts_only(depth[i], poses[i], cam, H, W) for i in range(min(8, B))], 1) / min(8, B) for _ in range(3))
    step = jax.vmap(functools.partial(P.project_depth, camera=cam))
    donated, copied = jax.jit(step, donate_argnums=0), jax.jit(step)
    rows = []
    for b in batches:
        d, p = jnp.asarray(depth[:b]), jnp.asarray(poses[:b])
        state = {"amap": jax.vmap(lambda _: P.init_agent_map(H, W))(jnp.arange(b))}
        t0 = time.perf_counter()
        state["amap"] = jax.block_until_ready(donated(state["amap"], d, p))
        compile_s = time.perf_counter() - t0

        def call_donated():
            state["amap"] = donated(state["amap"], d, p)
            return state["amap"]

        ours_d = min(best_time(call_donated, 5) for _ in range(3)) / b
        copied(state["amap"], d, p)
        ours_c = min(best_time(lambda: copied(state["amap"], d, p), 5) for _ in range(3)) / b
        name = f"project_depth 128x128 -> {H}x{W}"
        rows.append(Row(name + " (donated)", b, 1e3 * ours_d, 1e3 * ref_s, "NumPy reference, points + carving", compile_s, ">= 3x"))
        rows.append(Row(name + " (donated)", b, 1e3 * ours_d, 1e3 * counts_s, "NumPy counts only, no carving (original)", compile_s, ""))
        rows.append(Row(name + " (map copied)", b, 1e3 * ours_c, 1e3 * ref_s, "NumPy reference, points + carving", compile_s, ">= 3x"))
    return rows
