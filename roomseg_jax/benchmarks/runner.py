"""Whole-run throughput of the batch runner: B episodes together vs one episode at a time.

``python -m roomseg_jax.benchmarks.table --only runner``. Procedural apartments (the demo's generator),
``door_source="gt"`` unless ROOMSEG_BENCH_DOORS=detector; batch compaction on unless
ROOMSEG_BENCH_COMPACT=0; batch sizes ROOMSEG_BENCH_BATCHES (default ``16``; e.g. ``16,64``: one row
each, 4 apartments x B / 4 starts); the B = 1 reference runs the first batch's episodes one at a
time (ROOMSEG_BENCH_REF_EPISODES=k: its first k). Each configuration first runs a short warm-up (same shapes, 30-step budget,
and ``BatchRunner.precompile``: the wavefront at every ready-batch size and the smaller batch sizes
compaction shrinks to, which the warm-up's episodes, all ending together, would not reach) so that
compile time is measured apart; then the measured run goes to completion. "waste" = the share of
slot-steps (rollout steps x device batch) that moved no agent (finished or waiting ones, rendered all
the same under vmap). "ours" = wall
milliseconds per agent-step over the whole run (host work, detector and writing included; the compile
seconds of programs first met inside the run, e.g. a planning window the warm-up did not reach,
printed apart and left out: whichever configuration runs first in the process would pay them) at batch
B; "reference" = the same pipeline one episode at a time (B = 1) in the same process. Prints the time
split (scan / rollout = render + map + plan, wavefront, detector, host, write), the amortised wall
time per episode next to the paper's 363 s (Table II, 1000 steps, i9-12900K + Habitat) and a hash of
the episodes' outputs (``outputs_hash``).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

from roomseg_jax.benchmarks.harness import Row


def _measure(scenes, infos, specs, door_source: str, batch: int, max_steps=None, compact: bool = True):
    from roomseg_jax import compile_cache
    from roomseg_jax.config import Config
    from roomseg_jax.explore.run.outputs import split_totals
    from roomseg_jax.methods import run_batches
    config = Config().replace({"runner.door_source": door_source, "runner.compact": compact})
    # one episode at a time meets each scene's own grid shape (a batch pads them to its largest):
    # the warm-up takes an episode of every scene then
    warm_specs = specs[:batch] if batch > 1 else list({s.scene: s for s in reversed(specs)}.values())
    with tempfile.TemporaryDirectory() as warm:
        t0 = time.perf_counter()
        run_batches(scenes, infos, warm_specs, config.replace({"runner.step_budget": 30}),
                    warm, batch, seed=0, precompile=True)
        compile_s = time.perf_counter() - t0
    meter = compile_cache.meter()
    with tempfile.TemporaryDirectory() as out:
        snap = meter.snapshot()
        t0 = time.perf_counter()
        res, splits = run_batches(scenes, infos, specs, config.replace({"runner.step_budget": max_steps}),
                                  out, batch, seed=0)
        wall = time.perf_counter() - t0
        outputs = outputs_hash(out)
    # programs first met inside the run (e.g. a window shape the warm-up did not reach): compiled in
    # whichever configuration runs first in this process, so they are counted apart, not in the rate
    in_run = meter.since(snap)
    total = split_totals(splits)
    steps = total["counts"]["agent_steps"]
    waste = 1 - steps / max(total["counts"]["slot_steps"], 1)
    return dict(outputs=outputs, wall_s=wall - in_run["seconds"], run_compile_s=in_run["seconds"],
                run_programs=in_run["programs"], steps=steps, compile_s=compile_s, timers=total["timers"],
                episodes=len(res), waste=waste,
                precision=sum(r.get("precision", 0) for r in res) / max(len(res), 1),
                recall=sum(r.get("recall", 0) for r in res) / max(len(res), 1))


def outputs_hash(folder) -> str:
    """The first 10 hex digits of one sha256 over every episode's ``labels.npy`` and
    ``trajectory.json`` in ``folder``, in episode order: a code change that claims the same episodes
    (a speed-up) prints the same hash in its run and in the old code's (docs/DECISIONS.md 8.20)."""
    h = hashlib.sha256()
    for ep in sorted(Path(folder).glob("episode_*"), key=lambda p: int(p.name.split("_")[1])):
        for name in ("labels.npy", "trajectory.json"):
            h.update((ep / name).read_bytes())
    return h.hexdigest()[:10]


def _in_run(m: dict) -> str:
    return (f"{m['run_compile_s']:.1f} s compiling {m['run_programs']} programs inside the run "
            "(not in the figures above)")


def run(quick: bool) -> list[Row]:
    from roomseg_jax.suites import apartment_suite as build
    doors = os.environ.get("ROOMSEG_BENCH_DOORS", "gt")
    compact = os.environ.get("ROOMSEG_BENCH_COMPACT", "1") != "0"
    n_scenes = 2 if quick else 4
    # ROOMSEG_BENCH_BATCHES=16,64: one run per batch size, n_scenes x (B / n_scenes) starts each
    batches = [4] if quick else [int(x) for x in os.environ.get("ROOMSEG_BENCH_BATCHES", "16").split(",")]
    for b in batches:
        if b < n_scenes or b % n_scenes:
            raise ValueError(f"ROOMSEG_BENCH_BATCHES: each batch must be a multiple of {n_scenes} (the scenes), got {b}")
    suites = {b: build(n_scenes, b // n_scenes, seed0=500) for b in batches}   # not the demo's scenes
    # the reference runs the first batch's own episodes one at a time (the same work, per agent-step);
    # ROOMSEG_BENCH_REF_EPISODES=k: only its first k (quicker, but other scenes cost other per-step times)
    scenes, infos, specs = suites[batches[0]]
    n_ref = 1 if quick else int(os.environ.get("ROOMSEG_BENCH_REF_EPISODES", len(specs)))
    ref = _measure(scenes, infos, specs[:n_ref], doors, 1)
    per_step = lambda m: 1e3 * m["wall_s"] / max(m["steps"], 1)  # noqa: E731
    print(f"[runner] B=1: {ref['steps']} agent-steps in {ref['wall_s']:.1f} s = "
          f"{ref['steps'] / ref['wall_s']:.0f} agent-steps/s; {ref['wall_s'] / max(ref['episodes'], 1):.1f} s per episode; "
          f"{_in_run(ref)}; outputs {ref['outputs']}", file=sys.stderr)
    rows = []
    for b in batches:
        n_starts = b // n_scenes
        scenes, infos, specs = suites[b]
        ours = _measure(scenes, infos, specs, doors, b, compact=compact)
        gross = ours["wall_s"] + ours["run_compile_s"]   # the stage timers hold the in-run compiles
        share = {k: f"{100 * v / gross:.0f}%" for k, v in ours["timers"].items()}
        print(f"[runner] B={b}: {ours['steps']} agent-steps in {ours['wall_s']:.1f} s = "
              f"{ours['steps'] / ours['wall_s']:.0f} agent-steps/s (target >= 200); compact={compact}, "
              f"waste {100 * ours['waste']:.0f}% of slot-steps; compile+warm-up {ours['compile_s']:.1f} s; "
              f"split {share}; amortised {ours['wall_s'] / max(ours['episodes'], 1):.1f} s per episode "
              f"(paper: 363 s); P {100 * ours['precision']:.1f}% R {100 * ours['recall']:.1f}%; {_in_run(ours)}; "
              f"outputs {ours['outputs']}",
              file=sys.stderr)
        rows.append(Row(name=f"runner whole run, {n_scenes} apartments x {n_starts} starts, doors={doors} "
                             "(ms / agent-step)",
                        batch=b, ours_ms=per_step(ours), ref_ms=per_step(ref),
                        reference=f"same runner, B=1, {ref['episodes']} episodes",
                        compile_s=ours["compile_s"], target=">= 200 agent-steps/s (<= 5 ms)"))
    return rows
