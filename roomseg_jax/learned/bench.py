"""Throughput of the training rollout: environment steps per second at batch B.

    python -m roomseg_jax.learned.bench [--batch 64] [--rounds 3] [--repeats 2]

Builds B training episodes on the training scene pool (``train.scene_pool``, padded to the training
grid), runs :meth:`World.train_rollout` once to compile (reported apart), then ``--repeats`` timed
runs (``block_until_ready``). Reports slot-steps/s (planner-loop steps x B: every slot steps the
world each iteration, waiting ones with STOP) and agent-steps/s (actions the agents took: moves,
turns, scan turns, as the runner counts them), with the device kind.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np


def bench(batch: int = 64, rounds: int = 3, repeats: int = 2, seed: int = 0, pool_size: int = 8) -> dict:
    from roomseg_jax.learned import policy as pol
    from roomseg_jax.learned import train as tr
    from roomseg_jax.learned.rollout import RolloutConfig, World
    pool = tr.scene_pool(tr.TRAIN_SEEDS[:pool_size * 2], limit=pool_size)
    world = World(env_params=tr.TRAIN_ENV, cfg=RolloutConfig(rounds=rounds))
    params = pol.init_params(jax.random.PRNGKey(seed))
    rng = np.random.default_rng(seed)
    scenes, starts = pool.sample(rng, batch)
    t = time.perf_counter()
    ep = world.start(jax.random.PRNGKey(seed), scenes, starts)
    jax.block_until_ready(ep.env.n_explored)
    t_start = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(world.train_rollout(params, ep, scenes, jax.random.PRNGKey(1))[1].reward)
    t_compile = time.perf_counter() - t
    runs = []
    for r in range(repeats):
        t = time.perf_counter()
        _, traj = world.train_rollout(params, ep, scenes, jax.random.PRNGKey(2 + r))
        jax.block_until_ready(traj.reward)
        dt = time.perf_counter() - t
        slot = int(np.asarray(traj.env_steps).sum()) * batch
        agent = int(np.asarray(traj.steps).sum())
        runs.append(dict(seconds=dt, slot_steps=slot, agent_steps=agent))
    best = min(runs, key=lambda x: x["seconds"])
    out = dict(batch=batch, rounds=rounds, device=jax.devices()[0].device_kind, start_s=round(t_start, 2),
               compile_and_first_run_s=round(t_compile, 2), runs=runs,
               slot_steps_per_s=round(best["slot_steps"] / best["seconds"], 1),
               agent_steps_per_s=round(best["agent_steps"] / best["seconds"], 1),
               decisions_per_s=round(batch * rounds / best["seconds"], 2))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    r = bench(args.batch, args.rounds, args.repeats)
    print(f"training rollout B={r['batch']} x {r['rounds']} rounds on {r['device']}: "
          f"{r['slot_steps_per_s']} slot-steps/s, {r['agent_steps_per_s']} agent-steps/s, "
          f"{r['decisions_per_s']} decisions/s (start {r['start_s']} s, compile + first run "
          f"{r['compile_and_first_run_s']} s)")
    print(r)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
