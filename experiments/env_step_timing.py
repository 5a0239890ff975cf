"""``python -m experiments.env_step_timing MAP [MAP ...]``: milliseconds per ``sim.env.step`` (state
donated, one agent, 40 turns and 40 forwards after a warm-up call) on real furnished maps of
``../shared/data/ipa_maps`` (or ``$ROOMSEG_DATA``), padded to their size bucket as the runner pads
them: the cost that grows with the map (docs/DECISIONS.md 8.10).
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.shared_data import ipa_maps_dir, missing_message


def step_ms(name: str, n: int = 40) -> tuple[float, float]:
    """(turn ms, forward ms) per step on map ``name``."""
    from roomseg_jax.explore.config import Config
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
    scenes = adapter.select([scene], [0], bucket_shape(pa.shape, cfg.runner.size_buckets))
    start = np.stack(sample_starts(pa, 1, seed=3)).astype(np.float32)
    times = []
    for action in (sim_env.Action.TURN_LEFT, sim_env.Action.FORWARD):
        state = adapter.reset(sim_env.agent_keys(jax.random.PRNGKey(0), [0]), scenes, start)
        a = jnp.full((1,), int(action), jnp.int32)
        state, _ = sim_env.step(cfg.env, scenes, state, a, donate=True)
        jax.block_until_ready(state.pose)
        t = time.perf_counter()
        for _ in range(n):
            state, _ = sim_env.step(cfg.env, scenes, state, a, donate=True)
        jax.block_until_ready(state.pose)
        times.append(1000.0 * (time.perf_counter() - t) / n)
    return times[0], times[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("maps", nargs="+", help="ipa map names, e.g. lab_c_scan office_g")
    args = ap.parse_args(argv)
    if ipa_maps_dir() is None:
        print(missing_message(), file=sys.stderr)
        return 2
    print("| map | turn ms | forward ms |\n|---|---:|---:|")
    for name in args.maps:
        turn, fwd = step_ms(name)
        print(f"| {name} | {turn:.1f} | {fwd:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
