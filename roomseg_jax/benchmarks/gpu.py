"""Batch-runner throughput on whatever device jax sees (``make bench-gpu``): agent-steps/s and episodes/s.

``python -m roomseg_jax.benchmarks.gpu [--quick] [--batches 64,256,1024] [--steps 60] [--doors gt]
[--devices 0] [--json FILE]``. For every batch size B: B episodes (procedural cluttered apartments of
the demo's generator, ``suites.apartment_suite``, 16 scenes with B / 16 starts each; fewer
scenes for B < 16) run together as one device batch with a short step budget (``--steps``,
``runner.step_budget``) to the end. A warm-up first runs the same batch with a 20-step budget and
``BatchRunner.precompile`` (the wavefront at every ready-batch size, the rollout at every batch size
compaction shrinks to), so that the measured run holds (almost) no compile; the warm-up's seconds are
reported as ``warmup_s``. Figures: agent-steps (actions of live agents) / wall seconds of the measured
run, finished episodes / wall seconds, the share of slot-steps that moved no agent (``waste``), and
the time split (rollout = render + map + plan on the device; wavefront; detector / door extraction;
host; write). Everything host-side is included: it is the whole pipeline, not the kernels.

``--quick`` (B = 4, 8, 30-step budget) runs on a CPU in a few minutes: the script is checked there;
the GPU figures come from a machine with a GPU (``pip install -e '.[cuda]'``). ``--devices N``:
``runner.devices`` (0: every local device, the batch sharded over them; ``explore/run/sharding.py``).
The persistent compilation cache is on (``compile_cache``) unless ``--no-cache`` or ``ROOMSEG_NO_CACHE``.
Prints one table with the device's name and writes the rows as JSON (``--json``, default
``bench_gpu.json``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
from pathlib import Path

FULL = (64, 256, 1024)
QUICK = (4, 8)
N_SCENES = 16


def device_info() -> dict:
    import jax
    devs = jax.local_devices()
    return dict(platform=jax.default_backend(), device=devs[0].device_kind, n_devices=len(devs),
                jax=jax.__version__, host=platform.node(), cpu=platform.processor() or platform.machine())


def measure(batch: int, steps: int, doors: str, devices: int, seed0: int = 700) -> dict:
    """One batch size: warm-up (compile) then the measured run; returns the row."""
    from roomseg_jax.config import Config
    from roomseg_jax.explore.run.outputs import split_totals
    from roomseg_jax.suites import apartment_suite
    from roomseg_jax.methods import run_batches
    n_scenes = min(N_SCENES, batch)
    t0 = time.perf_counter()
    scenes, infos, specs = apartment_suite(n_scenes, int(math.ceil(batch / n_scenes)), seed0=seed0)
    specs = specs[:batch]
    scenes_s = time.perf_counter() - t0
    config = Config().replace({"runner.door_source": doors, "runner.devices": devices})
    with tempfile.TemporaryDirectory() as warm:
        t0 = time.perf_counter()
        run_batches(scenes, infos, specs, config.replace({"runner.step_budget": 20}), warm, batch, seed=0,
                    precompile=True)
        warmup_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        res, splits = run_batches(scenes, infos, specs, config.replace({"runner.step_budget": steps}),
                                  out, batch, seed=0)
        wall = time.perf_counter() - t0
    total = split_totals(splits)
    counts, timers = total["counts"], total["timers"]
    compile_s = sum(s["compile"]["seconds"] for s in splits)
    return dict(batch=batch, scenes=n_scenes, step_budget=steps, doors=doors, episodes=len(res),
                agent_steps=counts["agent_steps"], wall_s=round(wall, 3),
                agent_steps_per_s=round(counts["agent_steps"] / wall, 1), episodes_per_s=round(len(res) / wall, 3),
                waste=round(1 - counts["agent_steps"] / max(counts["slot_steps"], 1), 3),
                rollouts=counts["rollouts"], compile_in_run_s=round(compile_s, 2), warmup_s=round(warmup_s, 1),
                scenes_s=round(scenes_s, 1), split={k: round(v / wall, 3) for k, v in timers.items()})


def table(info: dict, rows: list[dict]) -> str:
    head = (f"batch runner on {info['device']} ({info['platform']}, {info['n_devices']} device(s), "
            f"jax {info['jax']})")
    cols = ("B", "episodes", "agent-steps", "wall s", "agent-steps/s", "episodes/s", "waste", "warm-up s",
            "rollout", "host")
    lines = [head, " | ".join(cols)]
    for r in rows:
        lines.append(" | ".join(str(x) for x in (
            r["batch"], r["episodes"], r["agent_steps"], f"{r['wall_s']:.1f}", f"{r['agent_steps_per_s']:.0f}",
            f"{r['episodes_per_s']:.2f}", f"{100 * r['waste']:.0f}%", f"{r['warmup_s']:.0f}",
            f"{100 * r['split'].get('rollout', 0):.0f}%", f"{100 * r['split'].get('host', 0):.0f}%")))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m roomseg_jax.benchmarks.gpu", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="B = 4, 8 and a 30-step budget (a CPU check)")
    ap.add_argument("--batches", help="comma-separated batch sizes (default 64,256,1024; --quick: 4,8)")
    ap.add_argument("--steps", type=int, help="step budget per episode (default 60; --quick: 30)")
    ap.add_argument("--doors", default="gt", choices=("gt", "rays", "detector", "none"),
                    help="door source (default gt: no detector, the device work dominates)")
    ap.add_argument("--devices", type=int, default=0, help="runner.devices (0: all local devices)")
    ap.add_argument("--json", default="bench_gpu.json", help="where the rows go (default bench_gpu.json)")
    ap.add_argument("--no-cache", action="store_true", help="no persistent compilation cache")
    args = ap.parse_args(argv)
    batches = [int(b) for b in args.batches.split(",")] if args.batches else list(QUICK if args.quick else FULL)
    steps = args.steps or (30 if args.quick else 60)

    from roomseg_jax import compile_cache
    compile_cache.enable(off=args.no_cache)
    info = device_info()
    print(f"[bench-gpu] {info['device']} ({info['platform']}) x{info['n_devices']}; B = {batches}, "
          f"{steps}-step budget, doors={args.doors}", file=sys.stderr)
    rows = []
    for b in batches:
        t0 = time.perf_counter()
        rows.append(measure(b, steps, args.doors, args.devices))
        r = rows[-1]
        print(f"[bench-gpu] B={b}: {r['agent_steps_per_s']:.0f} agent-steps/s, {r['episodes_per_s']:.2f} "
              f"episodes/s ({time.perf_counter() - t0:.0f} s with warm-up)", file=sys.stderr)
        Path(args.json).write_text(json.dumps(dict(info, command=" ".join(sys.argv), rows=rows), indent=1))
    print(table(info, rows))
    print(f"rows written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
