"""``python -m experiments.env_step_timing MAP [MAP ...] [--batch B ...]``: milliseconds per
``sim.env.step`` (state donated, 40 turns and 40 forwards after a warm-up call) on real furnished maps
of ``../shared/data/ipa_maps`` (or ``$ROOMSEG_DATA``), padded to their size bucket as the runner pads
them: the cost that grows with the map (docs/DECISIONS.md 8.10), with full frames and with depth-only
frames (``views`` False: what a navigation step of the rollout renders, DECISIONS 8.11), each
measured ``--repeats`` times, alternating, in one process. ``--batch``: B agents, each in its own copy
of the scene (a batch of scenes, as the runner stacks them); the last column is per agent, so a batch
that pays shows under the B = 1 figure (DECISIONS 8.16).
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.shared_data import ipa_maps_dir, missing_message


def step_ms(name: str, n: int = 40, views: bool = True, batch: int = 1) -> tuple[float, float]:
    """(turn ms, forward ms) per step of ``batch`` agents on map ``name``; ``views`` False: depth-only frames."""
    from roomseg_jax.config import Config
    from roomseg_jax.sim import env as sim_env
    from roomseg_jax.sim.adapter import SimEnv
    from roomseg_jax.sim.maps_io import load_ipa
    from roomseg_jax.sim.scene import bucket_shape, passable
    from roomseg_jax.sim.starts import sample_starts
    d = ipa_maps_dir()
    scene = load_ipa(d / f"{name}.png", d / f"{name}_furnitures.png", d / f"{name}_gt_segmentation.png")
    cfg = Config()
    adapter = SimEnv(cfg.env, views=True)
    pa = np.asarray(passable(scene))
    scenes = adapter.select([scene] * batch, list(range(batch)), bucket_shape(pa.shape, cfg.runner.size_buckets))
    start = np.stack(sample_starts(pa, batch, seed=3)).astype(np.float32)
    times = []
    for action in (sim_env.Action.TURN_LEFT, sim_env.Action.FORWARD):
        state = adapter.reset(sim_env.agent_keys(jax.random.PRNGKey(0), list(range(batch))), scenes, start)
        a = jnp.full((batch,), int(action), jnp.int32)
        v = None if views else jnp.zeros((batch,), bool)
        state, _ = sim_env.step(cfg.env, scenes, state, a, donate=True, views=v)
        jax.block_until_ready(state.pose)
        t = time.perf_counter()
        for _ in range(n):
            state, _ = sim_env.step(cfg.env, scenes, state, a, donate=True, views=v)
        jax.block_until_ready(state.pose)
        times.append(1000.0 * (time.perf_counter() - t) / n)
    return times[0], times[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("maps", nargs="+", help="ipa map names, e.g. lab_c_scan office_g")
    ap.add_argument("--repeats", type=int, default=3, help="alternating measurements per map (the best is shown)")
    ap.add_argument("--batch", type=int, nargs="+", default=[1], help="agents per step (one scene copy each)")
    args = ap.parse_args(argv)
    if min(args.batch) < 1:
        ap.error(f"--batch: every batch size must be >= 1, got {args.batch}")
    if ipa_maps_dir() is None:
        print(missing_message(), file=sys.stderr)
        return 2
    print("| map | B | turn ms | forward ms | depth-only turn ms | depth-only forward ms | forward ratio "
          "| depth-only forward ms per agent |\n|---|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.maps:
        for b in args.batch:
            full, depth = [], []
            for _ in range(args.repeats):
                full.append(step_ms(name, batch=b))
                depth.append(step_ms(name, views=False, batch=b))
            (turn, fwd), (d_turn, d_fwd) = (tuple(map(min, zip(*m))) for m in (full, depth))
            print(f"| {name} | {b} | {turn:.1f} | {fwd:.1f} | {d_turn:.1f} | {d_fwd:.1f} | {fwd / d_fwd:.2f}x "
                  f"| {d_fwd / b:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
