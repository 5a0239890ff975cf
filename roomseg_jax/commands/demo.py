"""``roomseg demo``: the main job on the embedded default, no arguments needed (``make demo``).

Five seeded procedural cluttered apartments x four seeded starts run as ONE batch of 20 episodes
(one device call per step for all), with a progress bar over finished episodes; prints the table
(mean +- std over episodes) and where the pictures are. Re-running resumes: finished episodes are
kept and skipped (``--fresh`` starts over).
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

DEMO_SEEDS = (11, 12, 13, 14, 15)   # scene seeds (procedural:apartment:seed=N:clutter=0.3)
DEMO_STARTS = 4


def add_arguments(p):
    p.add_argument("--out", default="roomseg_demo", help="output folder (default: ./roomseg_demo)")
    p.add_argument("--scenes", type=int, default=len(DEMO_SEEDS), help="number of apartments")
    p.add_argument("--starts", type=int, default=DEMO_STARTS, help="starts per apartment")
    p.add_argument("--door-source", choices=["detector", "rays", "gt"], default="detector",
                   help="doors: detector = the paper's method (ray gaps + the vision detector + Eq. 2; "
                        "default); rays = ray gaps only; gt = ground-truth room boundaries, an oracle for testing")
    p.add_argument("--max-steps", type=int, default=None, help="step budget per episode (default: by area)")
    p.add_argument("--seed0", type=int, default=0, help="offset of the scene seeds (other apartments)")
    p.add_argument("--batch", type=int, default=None, help="episodes per device batch (default: all)")
    p.add_argument("--fresh", action="store_true", help="delete the output folder first")


def build(n_scenes: int, n_starts: int, seed0: int = 0):
    """(scenes, infos, specs): procedural apartments with seeded starts; episode k = scene * n_starts + j."""
    from roomseg_jax.commands.run import sample_starts, scene_info
    from roomseg_jax.explore.runner import EpisodeSpec
    from roomseg_jax.sim.maps_io import scene_from_spec
    scenes, infos, specs = [], [], []
    seeds = list(DEMO_SEEDS) + [100 + i for i in range(max(0, n_scenes - len(DEMO_SEEDS)))]
    for i, s in enumerate(seeds[:n_scenes]):
        spec = f"procedural:apartment:seed={s + seed0}:clutter=0.3"
        scene = scene_from_spec(spec)
        import numpy as np
        info = scene_info(scene, np.asarray(scene.room, np.int32), spec, "free")
        scenes.append(scene)
        infos.append(info)
        for j, st in enumerate(sample_starts(info.passable, n_starts, seed=1000 * (s + seed0) + 7)):
            specs.append(EpisodeSpec(k=len(specs), scene=i, start=st))
    return scenes, infos, specs


def main(args) -> int:
    from tqdm import tqdm

    from roomseg_jax.commands.run import run_batches, write_run_files
    from roomseg_jax.explore import outputs as out_io
    from roomseg_jax.explore.runner import RunnerConfig
    if args.scenes < 1 or args.starts < 1 or (args.batch is not None and args.batch < 1):
        print("roomseg demo: error: --scenes, --starts and --batch must be at least 1", file=sys.stderr)
        return 2
    if args.max_steps is not None and args.max_steps <= 0:
        print(f"roomseg demo: error: --max-steps must be positive, got {args.max_steps}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.fresh:
        shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scenes, infos, specs = build(args.scenes, args.starts, args.seed0)
    config = RunnerConfig(door_source=args.door_source, max_steps=args.max_steps)
    todo = sum(not out_io.episode_done(out, s.k) for s in specs)
    batch = args.batch or len(specs)
    where = "in one batch" if batch >= len(specs) else f"in batches of {batch}"
    print(f"roomseg demo: {len(scenes)} procedural apartments x {args.starts} starts = {len(specs)} episodes "
          f"{where} ({todo} to run), door source: {args.door_source}")
    with tqdm(total=len(specs), initial=len(specs) - todo, unit="episode") as bar:
        _, splits = run_batches(scenes, infos, specs, config, out, batch=batch, seed=0,
                                progress=bar.update)
    record = dict(command="demo", scenes=[i.name for i in infos], starts=args.starts, runner=repr(config),
                  wall_s=time.perf_counter() - t0)
    summary = write_run_files(out, len(specs), record, splits)
    print(out_io.format_table(summary))
    print(f"wall time {time.perf_counter() - t0:.0f} s; pictures: {out.resolve()}/episode_<k>/overlay.png; "
          f"summary: {out.resolve()}/summary.json")
    return 0
