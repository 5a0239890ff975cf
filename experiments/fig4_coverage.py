"""Fig. 4 of the paper: mean coverage-vs-steps curves with 95 % confidence bands, per scene and method.

    python -m experiments.fig4_coverage [--maps MAP ...] [--starts 10] [--seed 0] [--runs runs/table2] [--out results] [--quick]

Uses the same episode runs as ``table2_exploration`` (same ``--runs`` folder: episodes that exist
are not run again). Each episode's coverage ratio after every scan (coverage.json) is held until
the next scan and after the episode ends; the band is mean +- 1.96 standard errors over episodes.
Writes ``OUT/fig4_coverage.png`` and ``OUT/fig4_coverage.csv`` (step, scene, method, mean, low, high).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np

from experiments._episodes import (add_exploration_arguments, confidence_band, coverage_curves, load_episodes,
                                 run_method, write_csv)
from experiments.table2_exploration import DEFAULT_MAPS, QUICK, resolve_map
from roomseg_jax import env_vars, host_devices, run_folder

COLOURS = {"ours": "tab:red", "wfd": "tab:blue", "ffd": "tab:green"}


def curves_for(episodes_by_method: dict[str, list[dict]], n_points: int = 200):
    """Common step grid and (mean, low, high) per method."""
    max_steps = max(max(e["coverage"]["steps"][-1] for e in eps) for eps in episodes_by_method.values())
    grid = np.linspace(0, max_steps, n_points)
    return grid, {m: confidence_band(coverage_curves(eps, grid)) for m, eps in episodes_by_method.items()}


def plot(per_scene: dict[str, tuple], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(per_scene)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
    for ax, (scene, (grid, bands)) in zip(axes[0], per_scene.items()):
        for m, (mean, lo, hi) in bands.items():
            ax.plot(grid, 100 * mean, color=COLOURS.get(m), label=m)
            ax.fill_between(grid, 100 * lo, 100 * hi, color=COLOURS.get(m), alpha=0.2)
        ax.set(title=scene, xlabel="steps", ylabel="coverage ratio (%)", ylim=(0, 100))
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="lower right")
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_exploration_arguments(ap, quick_help=str(QUICK))
    args = ap.parse_args(argv)
    # the environment and the folders, before the first episode
    folders = {"--out": args.out, "--runs": args.runs}
    refused = env_vars.refusal("fig4_coverage") or run_folder.refuse_folders("fig4_coverage", folders)
    if refused:
        print(refused, file=sys.stderr)
        return 2
    host_devices.configure()   # before jax starts: a CPU's batch over two host devices
    maps = args.maps or (QUICK["maps"] if args.quick else DEFAULT_MAPS)
    starts = QUICK["starts"] if args.quick and "--starts" not in argv else args.starts
    per_scene, rows = {}, []
    try:
        for scene, map_arg in (resolve_map(m) for m in maps):
            eps = {m: load_episodes(run_method(m, map_arg, starts, args.seed, args.runs / scene / m, args.run_arg))
                   for m in args.methods}
            grid, bands = per_scene[scene] = curves_for(eps)
            for m, (mean, lo, hi) in bands.items():
                rows += [dict(step=float(s), scene=scene, method=m, mean=float(a), low=float(b), high=float(c))
                         for s, a, b, c in zip(grid, mean, lo, hi)]
    except (RuntimeError, FileNotFoundError, ValueError) as err:
        print(f"fig4_coverage: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    command = ("python -m experiments.fig4_coverage " + shlex.join(argv)).strip()
    plot(per_scene, args.out / "fig4_coverage.png", f"{command}  (seed {args.seed}, {starts} starts)")
    write_csv(rows, args.out / "fig4_coverage.csv")
    print(f"wrote {args.out / 'fig4_coverage.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
