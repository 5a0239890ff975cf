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

Every input is checked before any work starts (unreadable map, GT or furniture of another size,
zero starts, a step budget of 0, a start inside a wall) and reported as ``roomseg run: error: ...``.
The helpers here (``SimEnv``, ``scene_info``, ``sample_starts``, ``run_batches``) are shared with
``roomseg demo`` and the runner benchmark.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

CELL_M = 0.05


class InputError(ValueError):
    """Bad user input, reported before any work starts."""


# ----------------------------------------------------------------------------- environment adapter
class SimEnv:
    """``runner.EnvAdapter`` over ``roomseg_jax.sim.env`` (the embedded world).

    The environment ends an agent on STOP; the runner uses STOP only to hold an agent still inside a
    rollout, so the done flags are cleared before every step (budgets are the runner's). With
    ``views`` the step also hands back the frames (the runner keeps each scan's 12 for the detector).
    """

    def __init__(self, params=None, views: bool = True):
        from roomseg_jax.sim import env
        self.env = env
        self.params = params or env.EnvParams()
        self.views = views
        cam = self.params.camera
        self.view_shape = (cam.height, cam.width) if views else None
        self.cache_key = ("sim", self.params, views)
        # the noise draws split one key over the batch positions: compaction would change them
        p = self.params
        self.batch_invariant = max(p.motion_noise_m, p.turn_noise_deg, p.depth_noise) == 0

    def select(self, scenes, indices):
        from roomseg_jax.sim.scene import stack_scenes
        return stack_scenes([scenes[i] for i in indices])

    def reset(self, key, scenes, starts):
        return self.env.reset(self.params, key, scenes, starts)[0]

    def step(self, scenes, state, actions):
        import jax.numpy as jnp
        state = state.replace(done=jnp.zeros_like(state.done))
        state, obs = self.env.step(self.params, scenes, state, actions)
        return state, (dict(rgb=obs.rgb, depth=obs.depth) if self.views else {})

    def take(self, state, idx):
        """The state of slots ``idx`` (int[B']): every field but the batch's one PRNG key."""
        import jax
        return jax.tree.map(lambda x: x[idx], state.replace(key=None)).replace(key=state.key)

    def pose(self, state):
        return state.odom

    def maps(self, state):
        """Free = carved free or holding floor points (< 25 cm), and no obstacle-band point: floor seen
        past low furniture is free although no column carved it; cells with only high points (the
        unseen top of a wardrobe) are not."""
        from roomseg_jax.kernels.projection import explored_map, obstacle_map
        explored, obstacle = explored_map(state.amap), obstacle_map(state.amap)
        floor = state.amap.seen_free | (state.amap.hits[..., 0] > 0)
        return dict(free=floor & ~obstacle, obstacle=obstacle, explored=explored,
                    wall=obstacle_map(state.wall_map))


# ----------------------------------------------------------------------------- scenes and starts
def scene_info(scene, gt: np.ndarray | None, name: str, fill: str):
    """``runner.SceneInfo`` of one (unpadded) Scene; ``gt`` int32 in the scene's frame or None."""
    from roomseg_jax.explore.outputs import MapFrame
    from roomseg_jax.explore.runner import SceneInfo, gt_separators
    from roomseg_jax.sim.scene import passable
    h, w = scene.shape
    origin = tuple(float(x) for x in np.asarray(scene.origin_m))
    # "gt" doors: every boundary between two ground-truth rooms (door openings and open-plan cuts)
    return SceneInfo(passable=np.asarray(passable(scene)), gt=gt, doors=gt_separators(np.asarray(scene.room)),
                     frame=MapFrame(h, w, CELL_M, origin), crop=(h, w), name=name, fill=fill)


def sample_starts(passable: np.ndarray, k: int, seed: int, clearance_cells: float = 7.0) -> np.ndarray:
    """float32[k, 3] (row, col, heading): seeded starts in the largest free component, away from walls."""
    lab, n = ndimage.label(passable, structure=np.ones((3, 3), bool))
    if n == 0:
        raise InputError("the map has no free cell to start from")
    big = lab == (np.argmax(np.bincount(lab.ravel())[1:]) + 1)
    ok = big & (ndimage.distance_transform_edt(big) > clearance_cells)
    cells = np.argwhere(ok if ok.any() else big)
    rng = np.random.default_rng(seed)
    pick = cells[rng.choice(len(cells), size=k, replace=len(cells) < k)]
    heading = rng.uniform(-np.pi, np.pi, size=k)
    return np.concatenate([pick + 0.5, heading[:, None]], 1).astype(np.float32)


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


# ----------------------------------------------------------------------------- running
METHODS = ("ours", "wfd", "ffd")


def selector_factory(method: str, config):
    """``BatchRunner``'s per-episode selector factory for ``method``; None: the runner's own (ours)."""
    if method not in METHODS:
        raise InputError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "ours":
        return None
    from roomseg_jax.baselines.exploration import make_selector
    return lambda spec, shape: make_selector(method, spec.start[:2], shape, config.frontier)


def run_batches(scenes, infos, specs, config, out, batch: int, seed: int, progress=None, env=None,
                method: str = "ours", precompile: bool = False):
    """Runs ``specs`` in device batches of at most ``batch`` episodes; returns (results, time splits).
    ``precompile``: ``BatchRunner.precompile`` before each batch runs (warm-ups: compile apart)."""
    from roomseg_jax.explore.runner import BatchRunner
    env = env or SimEnv(views=config.door_source in ("detector", "rays"))  # frames only for vision doors
    factory = selector_factory(method, config)
    results, splits = [], []
    for i in range(0, len(specs), batch):
        chunk = specs[i:i + batch]
        runner = BatchRunner(env, scenes, infos, chunk, config, out, seed=seed + i, selector_factory=factory)
        if precompile:
            runner.precompile()
        results += runner.run(progress)
        splits.append(runner.time_split())
    return results, splits


def write_run_files(out: Path, n: int, config: dict, splits: list) -> dict:
    from roomseg_jax.explore import outputs as out_io
    summary = out_io.summarize(out, n)
    summary["time_split"] = splits
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "config.json").write_text(json.dumps(out_io.run_config_record(config), indent=1))
    return summary


def add_arguments(p):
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


def prepare(args):
    """Everything checked and built before the first device call: (scene, info, specs, config)."""
    from roomseg_jax.explore.runner import EpisodeSpec, RunnerConfig
    if args.start is None and args.starts < 1:
        raise InputError(f"--starts must be at least 1, got {args.starts}")
    if args.max_steps is not None and args.max_steps <= 0:
        raise InputError(f"--max-steps (the step budget) must be positive, got {args.max_steps}")
    if args.batch < 1:
        raise InputError(f"--batch must be at least 1, got {args.batch}")
    scene, gt, fill = load_map(args)
    info = scene_info(scene, gt, args.map, fill)
    if args.start:
        starts = np.stack([parse_start(s, info.frame) for s in args.start])
    else:
        starts = sample_starts(info.passable, args.starts, args.seed)
    from roomseg_jax.sim.env import check_starts
    try:
        check_starts(scene, starts)
    except ValueError as e:
        raise InputError(str(e)) from e
    specs = [EpisodeSpec(k=i, scene=0, start=s) for i, s in enumerate(starts)]
    config = RunnerConfig(door_source=door_source_of(args), max_steps=args.max_steps)
    return scene, info, specs, config


def door_source_of(args) -> str:
    """--door-source resolved: the detector for ours unless told; "none" for the frontier baselines."""
    method = getattr(args, "method", "ours")
    given = getattr(args, "door_source", None)
    if method == "ours":
        return given or "detector"
    if given is not None:
        raise InputError(f"--door-source does not apply to --method {method} (a frontier baseline looks for no doors)")
    return "none"


def main(args) -> int:
    from roomseg_jax.explore import outputs as out_io
    try:
        scene, info, specs, config = prepare(args)
    except InputError as e:
        print(f"roomseg run: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _, splits = run_batches([scene], [info], specs, config, out, args.batch, args.seed, method=args.method)
    record = dict(vars(args), door_source=config.door_source, runner=repr(config), wall_s=time.perf_counter() - t0)
    summary = write_run_files(out, len(specs), record, splits)
    print(out_io.format_table(summary))
    print(f"outputs in {out}/episode_<k>/ (labels.npy, labels.png, overlay.png, topology.json, metrics.json, "
          "map_free.npy)")
    return 0
