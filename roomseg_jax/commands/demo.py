"""``roomseg demo``: the main job on the embedded default, no arguments needed (``make demo``).

Five seeded procedural cluttered apartments x four seeded starts run as ONE batch of 20 episodes
(one device call per step for all), with a progress bar over finished episodes; prints the table
(mean +- std over episodes) and where the pictures are. The output folder follows
``roomseg_jax.run_folder``, as ``roomseg run``'s does: a fingerprint (the scenes, starts, seed
offset and resolved configuration) and a manifest are written before the first episode; re-running
with the same options resumes (finished episodes are kept and skipped), with other options it is
refused, naming what differs; ``--fresh`` removes the files the demo wrote (nothing else) and starts
over. ``--out`` and the counts are checked before jax is imported (``commands._validate``).
"""

from __future__ import annotations

import time
from pathlib import Path

# jax-free at import: ``roomseg demo`` reads the suite's sizes while it checks its arguments, before jax
# loads (issue 18); the suite's builder imports the world where it is called
from roomseg_jax.suites import DEMO_SEEDS, DEMO_STARTS, apartment_suite


def add_arguments(p):
    p.add_argument("--out", default="roomseg_demo", help="output folder (default: ./roomseg_demo)")
    p.add_argument("--scenes", type=int, default=len(DEMO_SEEDS), help="number of apartments")
    p.add_argument("--starts", type=int, default=DEMO_STARTS, help="starts per apartment")
    p.add_argument("--door-source", choices=["detector", "rays", "gt"], default=None,
                   help="doors: detector = the paper's method (ray gaps + the vision detector + Eq. 2; "
                        "default); rays = ray gaps only; gt = ground-truth room boundaries, an oracle for testing")
    p.add_argument("--max-steps", type=int, default=None, help="step budget per episode (default: by area)")
    p.add_argument("--seed0", type=int, default=0, help="offset of the scene seeds (other apartments)")
    p.add_argument("--batch", type=int, default=None, help="episodes per device batch (default: all)")
    p.add_argument("--fresh", action="store_true",
                   help="remove the demo run already in --out (the files it wrote; nothing else) first")
    from roomseg_jax.commands._config_args import add_config_arguments
    add_config_arguments(p)


def _shorthand(args) -> dict:
    """{dotted key: value} of the options that stand for configuration keys (None: not given)."""
    return {"runner.door_source": args.door_source, "runner.step_budget": args.max_steps}


def parts(args) -> dict:
    """The fingerprint parts known before the configuration is resolved."""
    return {"command": "demo", "scenes": args.scenes, "starts": args.starts, "seed0": args.seed0}


def entries(args) -> list[str]:
    from roomseg_jax import run_folder as RF
    return RF.planned(args.scenes * args.starts)


def validate(args) -> bool:
    """The counts, the configuration and the output folder, before jax is imported."""
    from roomseg_jax.commands import _validate as V
    if args.scenes < 1 or args.starts < 1 or (args.batch is not None and args.batch < 1):
        raise V.UsageError("--scenes, --starts and --batch must be at least 1")
    V.int_in("--scenes", args.scenes, 1, 1000, "apartments")
    V.int_in("--starts", args.starts, 1, V.MAX_STARTS, "starts per apartment")
    if args.max_steps is not None and args.max_steps <= 0:
        V.fail("--max-steps", args.max_steps, "expected a positive step budget (steps per episode)")
    V.int_in("--seed0", args.seed0, 0, V.MAX_SEED)
    V.config_tree(args, _shorthand(args))
    V.out_dir("--out", args.out)
    from roomseg_jax import run_folder as RF
    RF.check_run_folder(args.out, parts(args), args.fresh, entries(args))
    return True


def main(args) -> int:
    from roomseg_jax.commands import _validate as V
    try:
        getattr(args, "_checked", None) or validate(args)
    except V.UsageError as e:
        return V.report("demo", e)
    from roomseg_jax.commands._progress import EpisodeBar

    from roomseg_jax.commands._config_args import config_from_args
    from roomseg_jax.explore.run import outputs as out_io
    from roomseg_jax.config import ConfigError
    from roomseg_jax.methods import run_batches, write_run_files
    from roomseg_jax import run_folder as RF
    from roomseg_jax.commands.run import config_fingerprint
    try:
        config, _ = config_from_args(args, _shorthand(args))
        full = dict(parts(args), **config_fingerprint(config))
        RF.check_run_folder(args.out, full, args.fresh, entries(args))
    except (ConfigError, V.UsageError) as e:
        return V.report("demo", e)
    out = Path(args.out)
    if args.fresh:
        RF.clear_run(out)
    RF.write_fingerprint(out, full, parts(args), entries(args))
    from roomseg_jax import compile_cache
    t0, snap = time.perf_counter(), compile_cache.meter().snapshot()
    scenes, infos, specs = apartment_suite(args.scenes, args.starts, args.seed0)
    RF.drop_damaged(out, len(specs), say=lambda line: V.warn("demo", line))
    todo = sum(not out_io.episode_done(out, s.k) for s in specs)
    batch = args.batch or len(specs)
    where = "in one batch" if batch >= len(specs) else f"in batches of {batch}"
    print(f"roomseg demo: {len(scenes)} procedural apartments x {args.starts} starts = {len(specs)} episodes "
          f"{where} ({todo} to run), door source: {config.runner.door_source}")
    with EpisodeBar(len(specs), len(specs) - todo) as bar:
        _, splits = run_batches(scenes, infos, specs, config, out, batch=batch, seed=0, progress=bar)
    wall, compiled = time.perf_counter() - t0, compile_cache.meter().since(snap)
    record = dict(command="demo", scenes=[i.name for i in infos], starts=args.starts, wall_s=wall,
                  compile_s=compiled["seconds"], compile_cache=compile_cache.describe(compiled))
    summary = write_run_files(out, len(specs), record, config, splits)
    print(out_io.format_table(summary))
    print(compile_cache.compile_line(compiled, wall))
    print(f"wall time {time.perf_counter() - t0:.0f} s; pictures: {out.resolve()}/episode_<k>/overlay.png; "
          f"summary: {out.resolve()}/summary.json")
    return 0
