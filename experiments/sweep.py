"""Parameter sweep: a grid of overrides, one row per setting, for an offline segmenter or an exploration method.

    python -m experiments.sweep --method voronoi --grid max_area_for_merging=8,12.5,20 [--maps NAME ...] [--out results]
    python -m experiments.sweep --method ours --grid frontier.eps_cells=5,10,20 --grid policy.max_escapes=1,3 [--starts 4] [--runs runs/sweep]

Offline methods (morphological | distance | voronoi) segment the real maps (plain and furnished)
with each setting and report the mean precision / recall (roomseg_jax.metrics). Exploration
methods (ours | wfd | ffd) run their episodes per setting (all starts of a setting in one batch),
the names being keys of the configuration tree (``roomseg_jax.config``, dotted, e.g.
``nav.plan_inflate_cells``; every key is checked before the first episode runs), and report coverage, steps and, where the
runner scores them, precision / recall. Writes ``OUT/sweep_<method>.md`` and ``.csv`` with the command and seed.

``--backend ray [--address ADDR | --ray-cpus N]`` (exploration methods): every setting's ``roomseg
run`` goes with ``--backend ray`` (one Ray task per device batch) and all of them are in flight at
once (``experiments._episodes.run_many``), on the cluster at ADDR or on a local Ray started for the
sweep with N CPUs; the run folders, the table and the episodes are those of the local backend. A
setting's starts form one batch (``roomseg run --batch``, default 16), so one task per setting;
``--run-arg=--batch=1`` makes every episode a task of its own.
"""

from __future__ import annotations

import argparse
import itertools
import shlex
import sys
from pathlib import Path

import numpy as np

from experiments._episodes import (EXPLORATION_METHODS, add_backend_arguments, check_overrides, load_episodes,
                                  mean_std, run_argv, run_many, write_csv)
from roomseg_jax import env_vars, host_devices, run_folder
from roomseg_jax.baselines.offline import SEGMENTER_NAMES


def parse_grid(items: list[str]) -> list[dict]:
    """["a=1,2", "b=x"] -> [{"a": 1, "b": "x"}, {"a": 2, "b": "x"}] (numbers and true / false parsed, the
    cartesian product)."""
    axes = []
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not name or not values:
            raise ValueError(f"--grid expects NAME=V1,V2,..., got {item!r}")
        axes.append([(name, _number(v)) for v in values.split(",")])
    return [dict(combo) for combo in itertools.product(*axes)] if axes else [{}]


def _number(v: str):
    if v.lower() in ("true", "false"):   # a switch (env.slide=false,true)
        return v.lower() == "true"
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def offline_row(method: str, setting: dict, maps_dir: Path, maps) -> dict:
    from experiments.table1_segmentation import VARIANTS
    from roomseg_jax.baselines._maps import IPA_RESOLUTION_M, free_mask, read_gray
    from roomseg_jax.baselines.offline import get_segmenter
    from roomseg_jax.metrics import ipa_gt_labels, segmentation_scores
    segment = get_segmenter(method)
    row = dict(setting)
    for variant, pattern in VARIANTS.items():
        scores = []
        for m in maps:
            gt = ipa_gt_labels(read_gray(maps_dir / f"{m}_gt_segmentation.png"))
            labels = segment(free_mask(read_gray(maps_dir / pattern.format(m))), IPA_RESOLUTION_M, **setting)
            scores.append(segmentation_scores(labels, gt))
        row[f"{variant}_precision"] = float(np.mean([s["precision"] for s in scores]))
        row[f"{variant}_recall"] = float(np.mean([s["recall"] for s in scores]))
    return row


def setting_runs(method: str, setting: dict, maps, runs: Path) -> list[tuple]:
    """[(map_args, run folder)] of one setting, one per map: ``RUNS/METHOD/TAG/SCENE``."""
    from experiments.table2_exploration import resolve_map
    tag = "_".join(f"{k}={v}" for k, v in setting.items()) or "default"
    return [(map_args, runs / method / tag / scene) for scene, map_args in (resolve_map(m) for m in maps)]


def active_rows(method: str, settings: list[dict], maps, starts: int, seed: int, runs: Path, extra=(),
                backend: str = "local", address: str | None = None, ray_cpus: int | None = None,
                progress: bool = False) -> list[dict]:
    """One row per setting. ``local``: setting after setting; ``ray``: the runs of every setting
    submitted to Ray together (``_episodes.run_many``)."""
    from tqdm import tqdm
    plan = [(s, setting_runs(method, s, maps, runs)) for s in settings]
    argvs = [[run_argv(method, map_args, starts, seed, out, extra, s) for map_args, out in rs] for s, rs in plan]
    if backend == "local":
        for rs_argv in tqdm(argvs, desc=f"sweep {method}", disable=not progress):
            run_many(rs_argv, "local", address, ray_cpus)
    else:
        run_many([a for rs_argv in argvs for a in rs_argv], backend, address, ray_cpus)
    return [_row(s, [out for _, out in rs]) for s, rs in plan]


def active_row(method: str, setting: dict, maps, starts: int, seed: int, runs: Path, extra=()) -> dict:
    return active_rows(method, [setting], maps, starts, seed, runs, extra)[0]


def _row(setting: dict, run_dirs) -> dict:
    eps = [e for d in run_dirs for e in load_episodes(d)]
    row = dict(setting, episodes=len(eps))
    for key in ("coverage_ratio", "coverage_m2", "steps", "wall_s", "precision", "recall"):
        if all(key in e for e in eps):
            row[key] = mean_std(e[key] for e in eps)[0]
    return row


def _cell(key: str, v) -> str:
    if isinstance(v, float) and ("precision" in key or "recall" in key or key == "coverage_ratio"):
        return f"{100 * v:.1f}"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def markdown(rows: list[dict], method: str, command: str, seed: int) -> str:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    lines = [f"# Sweep: {method}", "", f"Command: `{command}`  ", f"Seed: {seed}. Precision / recall / coverage in %.", "",
             "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_cell(k, r.get(k, "")) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", required=True, choices=SEGMENTER_NAMES + EXPLORATION_METHODS)
    ap.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2")
    ap.add_argument("--maps", nargs="+")
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=Path, default=Path("runs/sweep"))
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--run-arg", action="append", default=[], help="extra argument for roomseg run (repeatable)")
    add_backend_arguments(ap)
    args = ap.parse_args(argv)
    # the environment and the folders, before the first episode
    folders = {"--out": args.out, "--runs": args.runs}
    refused = env_vars.refusal("sweep") or run_folder.refuse_folders("sweep", folders)
    if refused:
        print(refused, file=sys.stderr)
        return 2
    host_devices.configure()   # before jax starts: a CPU's batch over two host devices
    from tqdm import tqdm

    from roomseg_jax import shared_data
    try:
        settings = parse_grid(args.grid)
        rows = []
        if args.method in SEGMENTER_NAMES:
            if args.backend != "local" or args.address is not None or args.ray_cpus is not None:
                raise ValueError(f"--backend / --address / --ray-cpus apply to the exploration methods "
                                 f"({', '.join(EXPLORATION_METHODS)}), not to the offline {args.method}")
            maps_dir = shared_data.ipa_maps_dir()
            if maps_dir is None:
                raise FileNotFoundError(shared_data.missing_message())
            maps = args.maps or ("lab_ipa", "lab_c_scan", "office_d")
            for s in tqdm(settings, desc=f"sweep {args.method}", disable=args.no_progress):
                rows.append(offline_row(args.method, s, maps_dir, maps))
        else:
            check_overrides(settings)
            from roomseg_jax.backends import check_backend
            check_backend(args.backend, args.address, args.ray_cpus)
            maps = args.maps or ("procedural:apartment:seed=0",)
            rows = active_rows(args.method, settings, maps, args.starts, args.seed, args.runs, args.run_arg,
                               args.backend, args.address, args.ray_cpus, progress=not args.no_progress)
    except (ValueError, TypeError, RuntimeError, FileNotFoundError) as err:
        print(f"sweep: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    command = ("python -m experiments.sweep " + shlex.join(argv)).strip()
    (args.out / f"sweep_{args.method}.md").write_text(markdown(rows, args.method, command, args.seed))
    write_csv(rows, args.out / f"sweep_{args.method}.csv")
    print(f"wrote {args.out / f'sweep_{args.method}.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
