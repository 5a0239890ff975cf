"""Table I of the paper: room-segmentation precision / recall per map and on average.

    python -m experiments.table1_segmentation [--maps NAME ...] [--fold A|B|all] [--methods M ...] [--out results]
        [--seed 0] [--quick] [--robot L [--robot-seed N]] [--frames gt|geometry]

For every real ipa map (../shared/data/ipa_maps, see roomseg_jax.shared_data) and both variants --
``plain`` (NAME.png) and ``furnished`` (NAME_furnitures.png) -- each method segments the map and is
scored against NAME_gt_segmentation.png with ``roomseg_jax.metrics.segmentation_scores`` (Bormann et
al. definitions; per-room mean precision / recall, area-weighted variants in the CSV).

Offline methods (morphological, distance, voronoi) run on the complete map. A method is a callable
``(gray uint8[H, W], resolution_m, seed) -> labels int32[H, W]``; ``METHODS`` is the registry.
With ``--active K`` the active method runs K episodes per map and variant through ``roomseg run
--map NAME.png [--furniture NAME_furnitures.png] --gt ...`` (episodes under ``--runs``, resumable); its column is the mean over the
episodes of each episode's scores ("active doors only": the same episodes' rooms bounded by doors
only, the paper's segmentation, from each ``metrics.json``), and where the episodes saved the map they built
(``episode_<k>/map_free.npy``) the offline methods also run on that map ("METHOD@explored").

Rows also carry the map's fold (``experiments.folds``). The published segmentations (MAORIS on the
plain maps, DuDe on the furnished ones; ``experiments.anchors``, ``../shared/data/anchors``) are rows
scored the same way, and a section compares every method with them on the maps they cover; where the
folder is absent they are left out with a message. ``--robot L`` scores every method on the maps'
robot-built versions of level L (``sim.robot_map``, seed ``--robot-seed``; ground truth turned with
them; the published rows do not apply to them) and runs the active method on that world;
``--frames geometry`` runs the active method in the ground-truth-free world (``sim.openings``).

Writes ``OUT/table1_offline.md`` (furnished vs plain side by side, the command and seed at the top)
and ``OUT/table1_offline.csv`` (one row per map x variant x method); with ``--active``
``OUT/table1_segmentation.md`` / ``.csv`` instead; ``_robotL`` / ``_geometry`` are appended to the
name for those options. Coverage guard (``experiments._guard``): with
``--active``, every episode below 95 % coverage is printed per map and variant with its termination
and the rooms it left, and listed in the markdown.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from experiments import _guard, anchors
from experiments._episodes import write_csv
from experiments.folds import ALL_MAPS, fold_of, maps_of
from roomseg_jax import env_vars, host_devices, run_folder, shared_data
from roomseg_jax.baselines._maps import IPA_RESOLUTION_M, free_mask, read_gray
from roomseg_jax.baselines.offline import SEGMENTER_NAMES, get_segmenter
from roomseg_jax.metrics import ipa_gt_labels, segmentation_scores
from roomseg_jax.sim.robot_map import degrade

VARIANTS = {"plain": "{}.png", "furnished": "{}_furnitures.png"}
QUICK_MAPS = ("lab_ipa", "lab_c_scan")  # the smoke configuration: two small maps
SCORE_KEYS = ("precision", "recall", "precision_area", "recall_area", "iou", "n_segments", "n_rooms")


def _offline(name):
    segment = get_segmenter(name)
    return lambda gray, resolution_m, seed: segment(free_mask(gray), resolution_m)


METHODS = {name: _offline(name) for name in SEGMENTER_NAMES}
OWN_METHODS = ("passages",)   # the project's own offline rule: not a competitor in the active check


def map_data(maps_dir: Path, m: str, robot: int = 0, robot_seed: int = 0) -> dict:
    """{"plain": gray, "furnished": gray, "gt": int32} of map ``m``: as published, or its robot-built
    version of level ``robot`` (the furnished one with the same defects plus its furniture)."""
    gt = ipa_gt_labels(read_gray(maps_dir / f"{m}_gt_segmentation.png"))
    gray = {v: read_gray(maps_dir / f.format(m)) for v, f in VARIANTS.items()}
    if not robot:
        return dict(gray, gt=gt)
    free = free_mask(gray["plain"])
    rm = degrade(free, robot, robot_seed, furniture=free & ~free_mask(gray["furnished"]), gt=gt)
    return {"plain": rm.plain, "furnished": rm.furnished, "gt": rm.gt}


def evaluate(maps_dir: Path, maps, methods, seed: int = 0, progress: bool = True, robot: int = 0,
             robot_seed: int = 0) -> list[dict]:
    """One dict per (map, variant, method): the fold, the scores, the segment count and the wall time (s)."""
    from tqdm import tqdm

    jobs = [(m, v, meth) for m in maps for v in VARIANTS for meth in methods]
    rows, data = [], {}
    for m, variant, meth in tqdm(jobs, desc="table1", unit="seg", disable=not progress):
        if m not in data:
            data = {m: map_data(maps_dir, m, robot, robot_seed)}
        t0 = time.perf_counter()
        labels = METHODS[meth](data[m][variant], IPA_RESOLUTION_M, seed)
        wall_s = time.perf_counter() - t0
        scores = segmentation_scores(labels, data[m]["gt"])
        rows.append(dict(map=m, fold=fold_of(m), variant=variant, method=meth, **{k: scores[k] for k in SCORE_KEYS},
                         time_s=round(wall_s, 3)))
    return rows


def evaluate_anchors(maps_dir: Path, anchors_dir: Path, maps) -> list[dict]:
    """The published segmentations' rows (``experiments.anchors``), for the maps that have one."""
    rows = []
    for m in maps:
        gt = ipa_gt_labels(read_gray(maps_dir / f"{m}_gt_segmentation.png"))
        for meth, (pattern, variant) in anchors.ANCHORS.items():
            path = anchors_dir / pattern.format(m)
            if path.is_file():
                scores = segmentation_scores(anchors.anchor_labels(path, gt), gt)
                rows.append(dict(map=m, fold=fold_of(m), variant=variant, method=meth,
                                 **{k: scores[k] for k in SCORE_KEYS}))
    return rows


def _mean_scores(score_list: list[dict]) -> dict:
    return {k: float(np.mean([s[k] for s in score_list])) for k in SCORE_KEYS}


def evaluate_active(maps_dir: Path, maps, starts: int, seed: int, runs: Path, progress: bool = True,
                    run_args=(), guard: list | None = None, variants=tuple(VARIANTS), robot: int = 0,
                    robot_seed: int = 0, frames: str = "gt") -> list[dict]:
    """Rows of the active method ("active") and of the offline methods on the explored maps ("M@explored"),
    for the given ``variants``, in the world of ``frames`` on the map of level ``robot``; ``guard``
    (a list, optional) gets the coverage guard's lines (``experiments._guard``)."""
    from tqdm import tqdm

    from experiments._episodes import episode_dirs, load_episodes, run_method
    rows = []
    for m, variant in tqdm([(m, v) for m in maps for v in variants], desc="table1 active", disable=not progress):
        gt_png = maps_dir / f"{m}_gt_segmentation.png"
        gt = map_data(maps_dir, m, robot, robot_seed)["gt"]
        mods = (f":robot={robot}:seed={robot_seed}" if robot else "") + \
            (":frames=geometry" if frames == "geometry" else "")
        map_args = ["--map", f"{maps_dir / m}.png{mods}", "--gt", gt_png]
        if variant == "furnished":
            map_args += ["--furniture", maps_dir / f"{m}_furnitures.png"]
        run_dir = run_method("ours", map_args, starts, seed, runs / m / variant, run_args)
        dirs = episode_dirs(run_dir)
        if guard is not None:
            guard += _guard.guard_lines(f"{m} {variant}", load_episodes(run_dir))
        active = [segmentation_scores(np.load(d / "labels.npy"), gt) for d in dirs]
        rows.append(dict(map=m, fold=fold_of(m), variant=variant, method="active", **_mean_scores(active),
                         episodes=len(dirs)))
        # the same episodes with the paper's door-only rooms (scored by the episode before its passage split)
        metrics = [json.loads((d / "metrics.json").read_text()) for d in dirs]
        if metrics and all("door_only_precision" in x for x in metrics):
            door = {k: float(np.mean([x.get(f"door_only_{k}", np.nan) for x in metrics])) for k in SCORE_KEYS}
            rows.append(dict(map=m, fold=fold_of(m), variant=variant, method="active doors only", **door,
                             episodes=len(dirs)))
        if dirs and all((d / "map_free.npy").is_file() for d in dirs):
            built = [np.load(d / "map_free.npy").astype(bool) for d in dirs]
            for name in SEGMENTER_NAMES:
                seg = get_segmenter(name)
                sc = [segmentation_scores(seg(f, IPA_RESOLUTION_M), gt) for f in built]
                rows.append(dict(map=m, fold=fold_of(m), variant=variant, method=f"{name}@explored", **_mean_scores(sc),
                                 episodes=len(dirs)))
    return rows


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def _cell(idx, m, v, meth) -> str:
    r = idx.get((m, v, meth))
    return "-" if r is None else f"{_pct(r['precision'])} / {_pct(r['recall'])}"


def _fold(m: str) -> str:
    return fold_of(m) if m in ALL_MAPS else "-"


def _columns(methods) -> list[tuple[str, str]]:
    """(method, variant) columns: both variants, but a published segmentation only on its own."""
    return [(meth, v) for meth in methods for v in VARIANTS
            if meth not in anchors.ANCHORS or anchors.ANCHORS[meth][1] == v]


def _mean_cell(idx, maps, meth, v) -> str:
    if not all((m, v, meth) in idx for m in maps):
        return "-"
    p = np.mean([idx[m, v, meth]["precision"] for m in maps])
    r = np.mean([idx[m, v, meth]["recall"] for m in maps])
    return f"**{_pct(p)} / {_pct(r)}**"


def _anchor_comparison(idx, methods, maps) -> list[str]:
    """Every method beside each published segmentation, on the maps and variant it covers, per fold."""
    lines = []
    for anchor, (_, v) in anchors.ANCHORS.items():
        covered = [m for m in maps if (m, v, anchor) in idx]
        if not covered:
            continue
        groups = [(f"fold {f}", [m for m in covered if _fold(m) == f]) for f in ("A", "B")] + [("all", covered)]
        groups = [(g, ms) for g, ms in groups if ms]
        lines += ["", f"Beside {anchor} ({v} maps it covers; mean P / R):", "",
                  "| method | " + " | ".join(f"{g} ({len(ms)} maps)" for g, ms in groups) + " |",
                  "|---|" + "---|" * len(groups)]
        for meth in methods:
            if meth in anchors.ANCHORS and meth != anchor:
                continue
            cells = [_mean_cell(idx, ms, meth, v) for _, ms in groups]
            if any(c != "-" for c in cells):
                lines.append(f"| {meth} | " + " | ".join(cells) + " |")
    return lines


def markdown(rows: list[dict], methods, maps, command: str, seed: int, guard: str = "", world: str = "") -> str:
    """Per map: its fold and the P / R of every method, plain and furnished side by side; then the
    mean over maps, per fold and over all ("-" where a method did not run on a variant, e.g.
    ``--active-variants furnished``); then every method beside the published segmentations."""
    idx = {(r["map"], r["variant"], r["method"]): r for r in rows}
    cols = _columns(methods)
    head = ["map", "fold"] + [f"{meth} {v} P / R" for meth, v in cols]
    lines = [
        "# Table I" + ("" if "active" in methods else " (offline part)") + ": room segmentation on the real ipa maps",
        "",
        f"Command: `{command}`  ",
        f"Seed: {seed} (the offline segmenters are deterministic; active episodes are seeded by it). "
        f"Resolution {IPA_RESOLUTION_M} m/px.  ",
        "Scores: per-room mean precision P and recall R in % (Bormann et al.; segments and rooms <= 100 px",
        "ignored). `plain` = NAME.png, `furnished` = NAME_furnitures.png, both against NAME_gt_segmentation.png.",
        "Published reference for context (ROSE2, offline, complete furnished maps, 20 maps): P 93.5, R 91.0.",
        "Folds (experiments/folds.py): A = development, B = figures only.  ",
        f"World / maps: {world or 'the maps as published; active runs in the ground-truth world'}.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for m in maps:
        cells = [m, _fold(m)] + [_cell(idx, m, v, meth) for meth, v in cols]
        lines.append("| " + " | ".join(cells) + " |")
    for fold in ("A", "B", None):
        group = [m for m in maps if fold is None or _fold(m) == fold]
        if group and (fold is None or len(group) < len(maps)):
            label = "**mean**" if fold is None else f"**mean fold {fold}**"
            cells = [label, f"{len(group)} maps"] + [_mean_cell(idx, group, meth, v) for meth, v in cols]
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Furnished minus plain (mean over maps, points):", "",
              "| method | dP | dR | dP area | dR area |", "|---|---|---|---|---|"]
    for meth in methods:
        if not all((m, v, meth) in idx for m in maps for v in VARIANTS):
            continue     # (a published segmentation has one variant only)
        d = {k: np.mean([idx[m, "furnished", meth][k] - idx[m, "plain", meth][k] for m in maps])
             for k in ("precision", "recall", "precision_area", "recall_area")}
        lines.append(f"| {meth} | {100 * d['precision']:+.1f} | {100 * d['recall']:+.1f} | "
                     f"{100 * d['precision_area']:+.1f} | {100 * d['recall_area']:+.1f} |")
    lines += ["", "Ports of ipa_room_segmentation with its default parameters (roomseg_jax/baselines; deviations in",
              "each module's docstring). Furniture splits rooms into pieces: recall falls for every method; the",
              "pieces lie inside one room each, so the per-room precision barely moves (area-weighted: see dP area)."]
    lines += _anchor_comparison(idx, methods, maps)
    if "active" in methods:
        lines += ["", _active_check(idx, methods, maps)]
    if guard:
        lines += ["", guard]
    return "\n".join(lines) + "\n"


def _active_check(idx, methods, maps) -> str:
    """The issues' checks: active precision and recall (furnished) against the best offline port per
    metric (issue 14: both >= 93 and each >= 3 points above), and its own furniture drop where the
    plain variant ran too."""
    def mean(meth, v, k="precision"):
        return float(np.mean([idx[m, v, meth][k] for m in maps]))
    # the ports of other people's segmenters; "passages" is this project's own rule
    offline = [m for m in methods if m in SEGMENTER_NAMES and m not in OWN_METHODS]   # not the published rows
    text = (f"Active, furnished: precision {_pct(mean('active', 'furnished'))}, recall "
            f"{_pct(mean('active', 'furnished', 'recall'))}")
    if all((m, "plain", "active") in idx for m in maps):
        text += f" (precision furnished minus plain {100 * (mean('active', 'furnished') - mean('active', 'plain')):+.1f} points)"
    for k in ("precision", "recall") if offline else ():
        best = max(offline, key=lambda m: mean(m, "furnished", k))
        text += (f"; best offline {k} on the complete furnished maps: {best} {_pct(mean(best, 'furnished', k))}"
                 f" -> difference {100 * (mean('active', 'furnished', k) - mean(best, 'furnished', k)):+.1f} points")
    return text + " (issue 14 target: both >= 93 and each >= +3 points over the best offline port)."




def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="+", help=f"map names (default: all 13; --quick: {' '.join(QUICK_MAPS)})")
    ap.add_argument("--fold", choices=["A", "B", "all"], default="all",
                    help="the maps of one fold (experiments/folds.py; A = development, B = figures only)")
    ap.add_argument("--robot", type=int, default=0, choices=range(4), metavar="L",
                    help="score on the maps' robot-built versions of level L (sim.robot_map; 0 = as published)")
    ap.add_argument("--robot-seed", type=int, default=0, help="seed of the robot-built maps (default 0)")
    ap.add_argument("--frames", choices=["gt", "geometry"], default="gt",
                    help="the active method's world: door frames at the GT's cuts, or at the map's own gaps")
    ap.add_argument("--no-anchors", action="store_true", help="leave out the published segmentations' rows")
    ap.add_argument("--methods", nargs="+", choices=sorted(METHODS), default=list(METHODS))
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="smoke configuration: two small maps")
    ap.add_argument("--active", type=int, default=0, metavar="K",
                    help="also run the active method, K episodes per map and variant (needs roomseg run)")
    ap.add_argument("--active-variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS),
                    help="the variants the active method runs on (default: both)")
    ap.add_argument("--runs", type=Path, default=Path("runs/table1"), help="episode outputs of --active (resumable)")
    ap.add_argument("--run-arg", action="append", default=[], help="extra argument for roomseg run, e.g. --run-arg=--max-steps")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    # the environment and the folders, before the first episode
    folders = {"--out": args.out, "--runs": args.runs}
    refused = env_vars.refusal("table1_segmentation") or run_folder.refuse_folders("table1_segmentation", folders)
    if refused:
        print(refused, file=sys.stderr)
        return 2
    host_devices.configure()   # before jax starts: a CPU's batch over two host devices
    maps_dir = shared_data.ipa_maps_dir()
    if maps_dir is None:
        print(f"table1_segmentation: {shared_data.missing_message()}", file=sys.stderr)
        return 2
    if args.robot_seed < 0:
        ap.error(f"--robot-seed must be a non-negative integer, got {args.robot_seed}")
    maps = args.maps or (QUICK_MAPS if args.quick else maps_of(args.fold))
    unknown = [m for m in maps if m not in ALL_MAPS]
    if unknown:
        print(f"table1_segmentation: {unknown} are in no fold; expected names among {', '.join(ALL_MAPS)}",
              file=sys.stderr)
        return 2
    missing = [m for m in maps if not (maps_dir / f"{m}_gt_segmentation.png").is_file()]
    if missing:
        print(f"table1_segmentation: no ground truth for {missing} in {maps_dir}", file=sys.stderr)
        return 2
    rows = evaluate(maps_dir, maps, args.methods, args.seed, progress=not args.no_progress, robot=args.robot,
                    robot_seed=args.robot_seed)
    methods = list(args.methods)
    anchor_dir = anchors.anchors_dir()
    if args.robot or args.no_anchors:
        pass        # published segmentations are of the maps as published
    elif anchor_dir is None:
        print(f"table1_segmentation: {anchors.missing_message()}", file=sys.stderr)
    else:
        rows += evaluate_anchors(maps_dir, anchor_dir, maps)
        methods += [a for a in anchors.ANCHORS if any(r["method"] == a for r in rows)]
    guard = ""
    if args.active:
        low: list[str] = []
        try:
            active_rows = evaluate_active(maps_dir, maps, args.active, args.seed, args.runs, not args.no_progress,
                                          args.run_arg, guard=low, variants=args.active_variants, robot=args.robot,
                                          robot_seed=args.robot_seed, frames=args.frames)
        except (RuntimeError, FileNotFoundError) as err:
            print(f"table1_segmentation: {err}", file=sys.stderr)
            return 2
        rows += active_rows
        methods += list(dict.fromkeys(r["method"] for r in active_rows))
        guard = _guard.report(low, len(maps) * len(args.active_variants))
        print(guard)
    args.out.mkdir(parents=True, exist_ok=True)
    command = "python -m experiments.table1_segmentation " + shlex.join(argv)
    stem = ("table1_segmentation" if args.active else "table1_offline") + \
        (f"_robot{args.robot}" if args.robot else "") + \
        ("_geometry" if args.frames == "geometry" and args.active else "")
    world = ", ".join(filter(None, [
        f"robot-built maps of level {args.robot} (sim.robot_map, seed {args.robot_seed})" if args.robot else "",
        "active runs in the ground-truth-free world (frames at the maps' own gaps)"
        if args.frames == "geometry" and args.active else ""]))
    (args.out / f"{stem}.md").write_text(markdown(rows, methods, maps, command.strip(), args.seed, guard, world))
    write_csv(rows, args.out / f"{stem}.csv")
    print(f"wrote {args.out / f'{stem}.md'} and {args.out / f'{stem}.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
