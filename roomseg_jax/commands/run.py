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

Parameters: ``--config FILE.yaml`` and ``--set KEY=VALUE`` (dotted keys of ``explore.config.Config``,
e.g. ``--set frontier.eps_cells=5``); ``config.json`` records the resolved tree. Compiled programs are
kept in the persistent cache (``roomseg_jax.compile_cache``; ``--no-cache`` or ``ROOMSEG_NO_CACHE=1``:
off); the run prints ``compile X s (cache hit|miss ...), run Y s`` under its table.

Every input is checked before any work starts (unreadable map, GT or furniture of another size,
zero starts, a step budget of 0, a start inside a wall or in a pocket the robot cannot leave, an
unknown configuration key) and reported
as ``roomseg run: error: ...``. The episodes run through ``roomseg_jax.methods.run_batches``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np



class InputError(ValueError):
    """Bad user input, reported before any work starts."""


def _read_gray(path: str, what: str) -> np.ndarray:
    import cv2
    if not Path(path).is_file():
        raise InputError(f"{what} {path}: no such file")
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{what} {path}: not a readable image")
    return img


def load_map(args):
    """(Scene, gt int32 | None, fill) from --map / --furniture / --gt, all checked first."""
    from roomseg_jax.sim import maps_io
    spec = args.map
    if spec.startswith("procedural:"):
        if args.furniture or args.gt:
            raise InputError("--furniture / --gt do not apply to a procedural scene (it has its own rooms)")
        try:
            scene = maps_io.scene_from_spec(spec, seed=args.seed)
        except ValueError as e:
            raise InputError(str(e)) from e
        return scene, np.asarray(scene.room, np.int32), "free"
    gt = None
    if Path(spec).suffix.lower() in (".yaml", ".yml"):
        if not Path(spec).is_file():
            raise InputError(f"map {spec}: no such file")
        if args.furniture:
            raise InputError("--furniture applies to ipa PNG maps only")
        try:
            scene = maps_io.load_ros(spec, args.gt, seed=args.seed)
        except (ValueError, OSError) as e:
            raise InputError(f"map {spec}: {e}") from e
        if args.gt:
            gt = np.where(np.asarray(scene.room) > 0, np.asarray(scene.room), 0).astype(np.int32)
        return scene, gt, "free"
    plain = _read_gray(spec, "map")
    for opt, what in ((args.furniture, "furniture map"), (args.gt, "ground truth")):
        if opt:
            img = _read_gray(opt, what)
            if img.shape != plain.shape:
                raise InputError(f"{what} {opt} is {img.shape[1]}x{img.shape[0]} px but the map {spec} is "
                                 f"{plain.shape[1]}x{plain.shape[0]} px: they must be the same size")
    if not (plain >= 250).any():
        raise InputError(f"map {spec}: no free pixel (free space must be >= 250)")
    scene = maps_io.load_ipa(spec, args.furniture, args.gt, seed=args.seed)
    if args.gt:
        from roomseg_jax.metrics import ipa_gt_labels
        gt = ipa_gt_labels(_read_gray(args.gt, "ground truth"))
    return scene, gt, "rooms"


def parse_start(text: str, frame) -> np.ndarray:
    """'X,Y[,THETA]' in map metres / radians -> float32[3] (row, col, heading) cells."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in (2, 3):
        raise InputError(f"--start {text!r}: expected X,Y or X,Y,THETA (metres, radians)")
    x, y = vals[:2]
    col = (x - frame.origin_xy[0]) / frame.resolution
    row = frame.height - (y - frame.origin_xy[1]) / frame.resolution
    # map heading (counter-clockwise from +x) -> grid heading (clockwise from +col)
    return np.array([row, col, -vals[2] if len(vals) == 3 else 0.0], np.float32)


def add_arguments(p):
    from roomseg_jax.commands._config_args import add_config_arguments
    from roomseg_jax.methods import METHODS
    p.add_argument("--method", choices=list(METHODS), default="ours",
                   help="ours = the paper's room-by-room explorer (default); wfd / ffd = frontier baselines")
    p.add_argument("--map", required=True,
                   help="ipa PNG map, ROS map_server YAML, or procedural:apartment|office[:seed=N][:clutter=X]")
    p.add_argument("--furniture", help="furnished variant of an ipa map (NAME_furnitures.png)")
    p.add_argument("--gt", help="ground truth (ipa: NAME_gt_segmentation.png); without it no scores")
    p.add_argument("--starts", type=int, default=1, help="number of episodes (seeded random starts)")
    p.add_argument("--start", action="append", metavar="X,Y[,THETA]",
                   help="explicit start in map metres (repeatable; replaces the random starts)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="output folder (a killed run resumes there)")
    p.add_argument("--door-source", choices=["detector", "rays", "gt"], default=None,
                   help="doors: detector = the paper's method (ray gaps + the vision detector + Eq. 2; "
                        "default); rays = ray gaps only; gt = ground-truth room boundaries, an oracle for testing; "
                        "not for --method wfd / ffd, which look for no doors")
    p.add_argument("--max-steps", type=int, help="step budget per episode (default: scaled to the free area)")
    p.add_argument("--batch", type=int, default=16, help="episodes per device batch")
    add_config_arguments(p)


def prepare(args):
    """Everything checked and built before the first device call: (scene, info, specs, config)."""
    from roomseg_jax.explore.scenes import scene_info
    from roomseg_jax.explore.types import EpisodeSpec
    from roomseg_jax.sim.scene import CELL_M
    from roomseg_jax.sim.starts import sample_starts
    if args.start is None and args.starts < 1:
        raise InputError(f"--starts must be at least 1, got {args.starts}")
    if args.max_steps is not None and args.max_steps <= 0:
        raise InputError(f"--max-steps (the step budget) must be positive, got {args.max_steps}")
    if args.batch < 1:
        raise InputError(f"--batch must be at least 1, got {args.batch}")
    config = config_of(args)
    scene, gt, fill = load_map(args)
    info = scene_info(scene, gt, args.map, fill)
    if args.start:
        starts = np.stack([parse_start(s, info.frame) for s in args.start])
    else:
        try:
            starts = sample_starts(info.passable, args.starts, args.seed,
                                   radius_cells=config.env.robot_radius_m / CELL_M)
        except ValueError as e:
            raise InputError(str(e)) from e
    from roomseg_jax.sim.env import check_starts
    from roomseg_jax.sim.starts import check_start_reach
    try:
        check_starts(scene, starts, config.env.robot_radius_m)
        check_start_reach(info.passable, starts, config.env.robot_radius_m / CELL_M, to_xy=info.frame.to_xy)
    except ValueError as e:
        raise InputError(str(e)) from e
    specs = [EpisodeSpec(k=i, scene=0, start=s) for i, s in enumerate(starts)]
    return scene, info, specs, config


def config_of(args):
    """The resolved configuration tree: --config, then --door-source / --max-steps, then --set; the
    frontier baselines get no doors ("none"; a door source given for them is an error)."""
    from roomseg_jax.commands._config_args import config_from_args
    from roomseg_jax.explore.config import ConfigError
    method = getattr(args, "method", "ours")
    try:
        config, explicit = config_from_args(args, {"runner.door_source": getattr(args, "door_source", None),
                                                   "runner.step_budget": getattr(args, "max_steps", None)})
        if method != "ours":
            if "runner.door_source" in explicit and config.runner.door_source != "none":
                raise InputError(f"--door-source does not apply to --method {method} "
                                 "(a frontier baseline looks for no doors)")
            config = config.replace({"runner.door_source": "none"})
    except ConfigError as e:
        raise InputError(str(e)) from e
    return config


def main(args) -> int:
    from roomseg_jax.explore import outputs as out_io
    try:
        scene, info, specs, config = prepare(args)
    except InputError as e:
        print(f"roomseg run: error: {e}", file=sys.stderr)
        return 2
    from roomseg_jax.methods import run_batches, write_run_files
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from roomseg_jax import compile_cache
    t0, snap = time.perf_counter(), compile_cache.meter().snapshot()
    _, splits = run_batches([scene], [info], specs, config, out, args.batch, args.seed, method=args.method)
    wall, compiled = time.perf_counter() - t0, compile_cache.meter().since(snap)
    record = dict(vars(args), door_source=config.door_source, wall_s=wall, compile_s=compiled["seconds"],
                  compile_cache=compile_cache.describe(compiled))
    summary = write_run_files(out, len(specs), record, config, splits)
    print(out_io.format_table(summary))
    print(compile_cache.compile_line(compiled, wall))
    print(f"outputs in {out}/episode_<k>/ (labels.npy, labels.png, overlay.png, topology.json, metrics.json, "
          "map_free.npy)")
    return 0
