"""``roomseg run``: K active-segmentation episodes on one map, batched.

CONTRACT: ``roomseg run [--method ours|wfd|ffd] --map M.png [--furniture M_furnitures.png]
[--gt M_gt_segmentation.png] --starts K --seed S --out DIR`` writes ``DIR/episode_<k>/labels.npy`` (int32, M's shape, 0 = no room),
``labels.png``, ``topology.json``, ``metrics.json`` and ``DIR/summary.json``; no scores without --gt.
``--map`` also takes a ROS map_server YAML or a procedural spec
``procedural:apartment|office[:seed=N][:clutter=X]`` (the grammar of ``roomseg render``, parsed by
``roomseg_jax.sim.maps_io.scene_from_spec``); a procedural scene scores against its own rooms.
``--method``: ``ours`` (the paper's room-by-room explorer, doors from ``--door-source``, default the
detector) or the frontier baselines ``wfd`` / ``ffd`` (``roomseg_jax.baselines.exploration``; they
look for no doors, so ``--door-source`` does not apply to them). Each episode folder also holds the
free space of the map it built, ``map_free.npy`` (bool, the labels' frame).

Parameters: ``--config FILE.yaml`` and ``--set KEY=VALUE`` (dotted keys of ``roomseg_jax.config.Config``,
e.g. ``--set frontier.eps_cells=5``); ``config.json`` records the resolved tree. Compiled programs are
kept in the persistent cache (``roomseg_jax.compile_cache``; ``--no-cache`` or ``ROOMSEG_NO_CACHE=1``:
off); the run prints ``compile X s (cache hit|miss ...), run Y s`` under its table, then the time
per stage (rollout, wavefront, detector, host, write) and the agent-steps per second.

Every input is checked before any work starts, most of it before jax or torch is imported
(``commands._validate``: paths, images and their sizes, starts and seed ranges, a YAML map's fields,
the ground truth holding rooms, the output folder, ``--config`` syntax), then, once the configuration
is resolved, unknown keys, the run folder's fingerprint (a folder holding a run with other
arguments is refused; ``--fresh`` clears it) and the detector weights, then the scene and the starts
(a start inside a wall or in a pocket the robot cannot leave). Each problem is one line,
``roomseg run: error: <option> <value>: <what was expected>``, exit code 2. The episodes run through
``roomseg_jax.backends.run_episodes`` with a progress bar on a terminal (``--quiet``: none):
``--backend local`` (default) in this process (``roomseg_jax.methods.run_batches``), ``--backend ray``
as one Ray task per device batch on the cluster at ``--address`` or a local Ray with ``--ray-cpus``
CPUs; same folder layout, same resume, same outputs at the same ``--batch``.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from roomseg_jax import run_folder as RF
from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError
from roomseg_jax.methods import METHODS   # imports no jax: --help and the checks stay fast


@dataclass
class Checked:
    """What :func:`validate` found: the map, the fingerprint parts known before jax."""

    map: V.MapInput
    parts: dict


def validate(args) -> Checked:
    """Every check that needs neither jax nor torch, cheapest first (``cli.main`` runs it before the
    compilation cache and the command; ``main`` runs it when called directly)."""
    if args.start is None:
        if args.starts < 1:
            raise UsageError(f"--starts must be at least 1, got {args.starts}")
        V.int_in("--starts", args.starts, 1, V.MAX_STARTS, "episodes (split a larger run over several folders)")
    elif len(args.start) > V.MAX_STARTS:
        raise UsageError(f"--start given {len(args.start)} times: expected at most {V.MAX_STARTS}")
    V.int_in("--seed", args.seed, 0, V.MAX_SEED)
    if args.max_steps is not None and args.max_steps <= 0:
        V.fail("--max-steps", args.max_steps, "expected a positive step budget (steps per episode)")
    if args.batch < 1:
        raise UsageError(f"--batch must be at least 1, got {args.batch}")
    if args.devices is not None and args.devices < 0:
        V.fail("--devices", args.devices, "expected 0 (all local devices), 1 (no sharding) or more")
    from roomseg_jax.backends import check_backend   # no jax; imports ray for --backend ray only
    try:
        check_backend(getattr(args, "backend", "local"), getattr(args, "address", None),
                      getattr(args, "ray_cpus", None))
    except ValueError as e:
        raise UsageError(str(e)) from None
    if args.method != "ours" and args.door_source is not None:
        raise UsageError(f"--door-source does not apply to --method {args.method} "
                         "(a frontier baseline looks for no doors)")
    cap = V.max_pixels(args.max_pixels)
    V.config_tree(args, shorthand(args))
    starts = [V.start_text(t) for t in args.start] if args.start else None
    m = V.map_input(args, cap)
    V.out_dir("--out", args.out)
    parts = V.run_parts(m, starts if starts is not None else args.starts, args.seed, args.method)
    RF.check_run_folder(args.out, parts, args.fresh, entries(args))
    return Checked(m, parts)


def entries(args) -> list[str]:
    """What this run writes into ``--out`` (its manifest, ``run_folder.planned``)."""
    return RF.planned(len(args.start) if args.start else args.starts)


def load_map(args, checked: Checked | None = None):
    """(Scene, gt int32 | None, fill) from --map / --furniture / --gt, checked first."""
    import numpy as np

    from roomseg_jax.sim import maps_io
    m = (checked or validate(args)).map
    spec = args.map
    try:
        if m.kind == "procedural":
            scene = maps_io.scene_from_spec(spec, seed=args.seed)
            return scene, np.asarray(scene.room, np.int32), "free"
        if m.kind == "grid":   # the one loader's map (ROSE2, a bag, .npy) on the working grid, as api.explore
            g = m.grid
            scene = g.scene(seed=args.seed, frames=(m.modifiers or {}).get("frames", "gt"))
            gt = None if g.gt is None else np.where(np.asarray(scene.room) > 0, scene.room, 0).astype(np.int32)
            return scene, gt, g.fill
        if m.kind == "yaml":
            scene = maps_io.load_ros(spec, args.gt, seed=args.seed)
            gt = None
            if args.gt:
                gt = np.where(np.asarray(scene.room) > 0, np.asarray(scene.room), 0).astype(np.int32)
            return scene, gt, "free"
        mods = maps_io.parse_map_modifiers(spec)
        scene = maps_io.load_ipa(mods["path"], args.furniture, args.gt, seed=args.seed, robot=mods["robot"],
                                 robot_seed=mods["seed"], frames=mods["frames"])
    except (ValueError, OSError) as e:
        raise UsageError(f"--map {spec}: {V.one_line(e)}") from e
    return scene, m.gt_rooms, "rooms"


def parse_start(text: str, frame):
    """'X,Y[,THETA]' in map metres / radians -> float32[3] (row, col, heading) cells."""
    import numpy as np
    vals = V.start_text(text)
    x, y = vals[:2]
    col = (x - frame.origin_xy[0]) / frame.resolution
    row = frame.height - (y - frame.origin_xy[1]) / frame.resolution
    # map heading (counter-clockwise from +x) -> grid heading (clockwise from +col)
    return np.array([row, col, -vals[2] if len(vals) == 3 else 0.0], np.float32)


def add_arguments(p):
    from roomseg_jax.commands._config_args import add_config_arguments
    p.add_argument("--method", choices=list(METHODS), default="ours",
                   help="ours = the paper's room-by-room explorer (default); wfd / ffd = frontier baselines")
    p.add_argument("--map", required=True,
                   help="ipa PNG map (modifiers PATH[:robot=0-3][:seed=N][:frames=gt|geometry]), ROS map_server YAML, "
                        "rose2:PNG[:gt=GT], a bag BAG[:TOPIC[@TIME]], OccupancyGrid values .npy "
                        "or procedural:apartment|office[:seed=N][:clutter=X]")
    p.add_argument("--furniture", help="furnished variant of an ipa map (NAME_furnitures.png)")
    p.add_argument("--gt", help="ground truth (ipa: NAME_gt_segmentation.png); without it no scores")
    p.add_argument("--starts", type=int, default=1,
                   help=f"number of episodes (seeded random starts; at most {V.MAX_STARTS})")
    p.add_argument("--start", action="append", metavar="X,Y[,THETA]",
                   help="explicit start in map metres (repeatable; replaces the random starts)")
    p.add_argument("--seed", type=int, default=0, help=f"seed of the starts and the episodes (0..{V.MAX_SEED})")
    p.add_argument("--out", required=True,
                   help="output folder: a killed run resumes there with the same arguments; a folder holding "
                        "a run with other arguments is refused (see --fresh)")
    p.add_argument("--fresh", action="store_true",
                   help="remove the run already in --out first: exactly the files its run_manifest.json lists "
                        "(episode folders, summary, config, fingerprint); your other files stay")
    p.add_argument("--door-source", choices=["detector", "rays", "gt"], default=None,
                   help="doors: detector = the paper's method (ray gaps + the vision detector + Eq. 2; "
                        "default); rays = ray gaps only; gt = ground-truth room boundaries, an oracle for testing; "
                        "not for --method wfd / ffd, which look for no doors")
    p.add_argument("--max-steps", type=int, help="step budget per episode (default: scaled to the free area)")
    p.add_argument("--batch", type=int, default=16, help="episodes per device batch")
    p.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local = the batches one after another in this process (default); ray = one Ray task per "
                        "device batch (per episode at --batch 1): pip install -e '.[ray]'")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="--backend ray: the Ray cluster to join (auto, HOST:6379, ray://HOST:10001); "
                        "default: a local Ray started for the run")
    p.add_argument("--ray-cpus", type=int, default=None, metavar="N",
                   help="--backend ray: CPUs of the local Ray started for the run (default: all)")
    p.add_argument("--max-pixels", type=int, default=None,
                   help=f"refuse maps larger than this many pixels (default {V.DEFAULT_MAX_PIXELS:,}, "
                        f"or ${V.MAX_PIXELS_ENV})")
    p.add_argument("--quiet", action="store_true", help="no progress bar (there is none when stderr is not a terminal)")
    p.add_argument("--devices", type=int, default=None, metavar="N",
                   help="local JAX devices the batch is sharded over (default: all, at most one per "
                        "episode; 1: none; a CPU shows two unless ROOMSEG_HOST_DEVICES says otherwise); "
                        "= --set runner.devices=N, same episodes")
    p.add_argument("--video", action="store_true",
                   help="a replay per episode (episode_<k>/replay.mp4: map, pose, doors and rooms as they grow); "
                        "= --set runner.video=true")
    add_config_arguments(p)


def _start_error(e: Exception, where: str) -> UsageError:
    """A start check's message, naming the option it came from instead of an index the user never gave."""
    return UsageError(f"{where}: {re.sub(r'^start [0-9]+ ', 'the start ', V.one_line(e))}")


def prepare(args, checked: Checked | None = None, config=None):
    """Everything checked and built before the first device call: (scene, info, specs, config)."""
    import numpy as np

    from roomseg_jax.explore.run.scenes import scene_info
    from roomseg_jax.explore.types import EpisodeSpec
    from roomseg_jax.sim.env import check_starts
    from roomseg_jax.sim.scene import CELL_M
    from roomseg_jax.sim.starts import check_start_reach, reach_components, sample_starts
    checked = checked or validate(args)
    config = config or config_of(args)
    scene, gt, fill = load_map(args, checked)
    info = scene_info(scene, gt, args.map, fill)
    radius_m = config.env.robot_radius_m
    radius = radius_m / CELL_M

    def nowhere():       # the map's fault, not a start's: say so, naming the robot's size
        if len(reach_components(info.passable, radius)[1]) < 2:
            return UsageError(f"--map {args.map}: the map has no place where the robot (radius {radius_m:.2f} m) "
                              f"fits: every free area is narrower than {2 * radius_m:.2f} m")
        return None
    if args.start:
        starts = np.stack([parse_start(s, info.frame) for s in args.start])
        for text, start in zip(args.start, starts):
            try:
                check_starts(scene, start[None], radius_m)
                check_start_reach(info.passable, start[None], radius, to_xy=info.frame.to_xy)
            except ValueError as e:
                raise nowhere() or _start_error(e, f"--start {text}") from e
    else:
        try:
            starts = sample_starts(info.passable, args.starts, args.seed, radius_cells=radius)
            check_starts(scene, starts, radius_m)
            check_start_reach(info.passable, starts, radius, to_xy=info.frame.to_xy)
        except ValueError as e:
            raise nowhere() or _start_error(e, f"--map {args.map}: no start where the robot (radius "
                                                f"{radius_m:.2f} m) fits and can move") from e
    specs = [EpisodeSpec(k=i, scene=0, start=s) for i, s in enumerate(starts)]
    return scene, info, specs, config


def shorthand(args) -> dict:
    """{dotted key: value} of the options that stand for configuration keys (None: not given)."""
    return {"runner.door_source": getattr(args, "door_source", None),
            "runner.step_budget": getattr(args, "max_steps", None),
            "runner.video": True if getattr(args, "video", False) else None,
            "runner.devices": getattr(args, "devices", None)}


def config_of(args):
    """The resolved configuration tree: --config, then --door-source / --max-steps, then --set; the
    frontier baselines get no doors ("none"; a door source given for them is an error)."""
    from roomseg_jax.commands._config_args import config_from_args
    from roomseg_jax.config import ConfigError
    method = getattr(args, "method", "ours")
    try:
        config, explicit = config_from_args(args, shorthand(args))
        if method != "ours":
            if "runner.door_source" in explicit and config.runner.door_source != "none":
                raise UsageError(f"--door-source does not apply to --method {method} "
                                 "(a frontier baseline looks for no doors)")
            config = config.replace({"runner.door_source": "none"})
    except ConfigError as e:
        raise UsageError(str(e)) from e
    return config


def config_fingerprint(config) -> dict:
    """The fingerprint parts of a resolved configuration: the tree without the keys that change no
    episode (``runner.devices``, ``runner.video``) and the door source."""
    tree = config.to_dict()
    tree["runner"] = {k: v for k, v in tree["runner"].items() if k not in ("devices", "video")}
    return V.config_parts(tree, config.runner.door_source)


def fingerprint(checked: Checked, config) -> dict:
    """The run folder's fingerprint parts: map content, starts, seed, method (from :func:`validate`)
    plus the resolved configuration tree and door source. Left out on purpose, as they change no
    episode: the batch size, the device count (``runner.devices``) and the replay (``runner.video``),
    so a resume with another batch or on other devices is the same run."""
    return dict(checked.parts, **config_fingerprint(config))


def main(args) -> int:
    try:
        checked = getattr(args, "_checked", None) or validate(args)
        config = config_of(args)
        parts = fingerprint(checked, config)
        RF.check_run_folder(args.out, parts, args.fresh, entries(args))
        if config.runner.door_source == "detector":
            V.detector_weights()
        if config.runner.devices > 1:   # more devices than jax sees: one line, not a traceback later
            from roomseg_jax.explore.run import sharding
            try:
                sharding.device_count(config.runner.devices)
            except ValueError as e:
                raise UsageError(f"--devices / runner.devices: {e}") from None
        scene, info, specs, config = prepare(args, checked, config)
    except UsageError as e:
        return V.report("run", e)
    for line in checked.map.warnings():      # once every check passed: a refusal stays one line
        V.warn("run", line)
    from roomseg_jax import compile_cache
    from roomseg_jax.commands._progress import EpisodeBar
    from roomseg_jax.explore.run import outputs as out_io
    from roomseg_jax.backends import compile_stats, run_episodes
    from roomseg_jax.methods import splits_that_ran, write_run_files
    out = Path(args.out)
    if args.fresh:
        RF.clear_run(out)
    args_record = {k: v for k, v in vars(args).items() if not k.startswith("_")}
    RF.write_fingerprint(out, parts, {k: args_record.get(k) for k in
                                      ("map", "furniture", "gt", "starts", "start", "seed", "method")},
                         entries(args))
    RF.drop_damaged(out, len(specs), say=lambda line: V.warn("run", line))
    todo = sum(not out_io.episode_done(out, s.k) for s in specs)
    t0, snap = time.perf_counter(), compile_cache.meter().snapshot()
    with EpisodeBar(len(specs), len(specs) - todo, disable=args.quiet or not sys.stderr.isatty()) as bar:
        backend = getattr(args, "backend", "local")
        _, splits = run_episodes(backend, [scene], [info], specs, config, out, args.batch, args.seed,
                                 method=args.method, progress=bar, address=getattr(args, "address", None),
                                 num_cpus=getattr(args, "ray_cpus", None))
    wall, compiled = time.perf_counter() - t0, compile_cache.meter().since(snap)
    if backend == "ray":  # compiled in the workers: their figures come with the time splits
        compiled = compile_stats(splits)
    record = dict(args_record, door_source=config.runner.door_source, wall_s=wall, compile_s=compiled["seconds"],
                  compile_cache=compile_cache.describe(compiled))
    summary = write_run_files(out, len(specs), record, config, splits)
    print(out_io.format_table(summary))
    print(compile_cache.compile_line(compiled, wall))
    print(out_io.stage_line(splits_that_ran(splits)))
    print(f"outputs in {out}/episode_<k>/ (labels.npy, labels.png, overlay.png, topology.json, metrics.json, "
          "map_free.npy)")
    return 0
