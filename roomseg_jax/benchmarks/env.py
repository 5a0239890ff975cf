"""Environment step (move + render + map update), batch 64 agents, 480x480 maps: ours (one jitted
batched step) vs the same pipeline stepped one agent at a time (jitted, batch 1), same run; both donate the state (maps updated in place).
Also reports device memory per agent (state arrays, and the scene when every agent has its own copy).

Scene: a procedural office padded to 480x480 cells (24 m x 24 m maps); random actions.
"""

from __future__ import annotations

import os
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy import ndimage

from roomseg_jax.benchmarks.harness import Row
from roomseg_jax.sim import env
from roomseg_jax.sim.generator import generate
from roomseg_jax.sim.scene import pad_scene, passable


def _starts(scene, n: int, rng) -> np.ndarray:
    clear = ndimage.distance_transform_edt(np.asarray(passable(scene))) > 5
    free = np.argwhere(clear)
    rc = free[rng.integers(len(free), size=n)] + 0.5
    return np.concatenate([rc, rng.uniform(-np.pi, np.pi, (n, 1))], 1).astype(np.float32)


def _nbytes(tree) -> int:
    return sum(int(x.nbytes) for x in jax.tree.leaves(tree))


def _time_steps(params, scene, state, actions, n: int) -> float:
    """Best wall seconds of one step over ``n`` steps (the machine is shared; also prints the mean
    process CPU seconds, less sensitive to load)."""
    state, _ = env.step(params, scene, state, actions[0], donate=True)             # compile
    jax.block_until_ready(state.pose)
    best, c0 = float("inf"), time.process_time()
    for k in range(n):
        t0 = time.perf_counter()
        state, obs = env.step(params, scene, state, actions[k % len(actions)], donate=True)
        jax.block_until_ready(obs.depth)
        best = min(best, time.perf_counter() - t0)
    cpu = (time.process_time() - c0) / n
    B = state.pose.shape[0]
    print(f"[env] batch {B}: best wall {best / B * 1e3:.2f} ms/agent-step ({B / best:.0f}/s), "
          f"process CPU {cpu / B * 1e3:.2f} ms/agent-step ({B / cpu:.0f} per CPU-second); "
          f"load average {os.getloadavg()[0]:.1f}")
    return best


def run(quick: bool = False) -> list[Row]:
    rng = np.random.default_rng(0)
    size = 160 if quick else 480
    B = 4 if quick else 64
    base = generate(1, "office", 0.4)
    scene = jax.tree.map(jnp.asarray, pad_scene(base, max(size, base.shape[0]), max(size, base.shape[1])))
    params = env.EnvParams()
    starts = _starts(base, B, rng)
    actions = jnp.asarray(rng.integers(0, 3, (8, B)), jnp.int32)
    state, _ = env.reset(params, jax.random.PRNGKey(0), scene, starts)
    state_mb = _nbytes(state) / B / 2**20
    t0 = time.perf_counter()
    ours = _time_steps(params, scene, state, actions, 2 if quick else 8)
    compile_s = time.perf_counter() - t0
    one, _ = env.reset(params, jax.random.PRNGKey(0), scene, starts[:1])
    n_one = 2 if quick else 4
    single = _time_steps(params, scene, one, actions[:, :1], n_one)
    scene_mb = _nbytes(scene) / 2**20
    H, W = scene.top_m.shape
    print(f"[env] memory per agent at {H}x{W}: state {state_mb:.1f} MiB; + its own scene copy {scene_mb:.1f} MiB "
          f"= {state_mb + scene_mb:.1f} MiB (target <= 20 MB)")
    return [Row(name=f"env.step move+render+2 map updates {H}x{W}, state {state_mb:.1f} MiB/agent "
                     f"(+{scene_mb:.1f} scene)", batch=B, ours_ms=ours / B * 1e3, ref_ms=single * 1e3,
                reference="same step, one agent per call", compile_s=compile_s,
                target=">= 500 agent-steps/s (<= 2 ms/agent-step)")]
