"""Start sweep (issue 40): K starts spread evenly over each map's reachable free space, so that a start
from which an episode stops early is looked for, not left to chance.

    python -m experiments.start_sweep --maps MAP ... [--starts 6] [--seed 0] [--method ours]
        [--runs runs/start_sweep] [--out results/start_sweep] [--batch 8] [--run-arg ARG ...]

MAP is what ``roomseg run --map`` accepts, or a bare ipa name (``office_a``: its plain map with its
furniture and ground truth, as in ``experiments.table2_exploration``). The starts are
``sim.starts.spread_starts`` (seeded farthest-point sampling over the cells where the robot fits in
the largest part of the map it can drive in), given to one ``roomseg run`` per map as ``--start
X,Y,THETA`` (the same runner and batches as the ``run`` command). Episodes are written as they end
and a killed sweep resumes (the run folder's fingerprint). Per map, under ``--out``:

- ``NAME.csv``: one row per start: the start (cells and metres), coverage, termination, steps, wall
  time, precision / recall (with a ground truth), whether the map-wide fallback fired
  (``stop_fallbacks``, ``mouth_goals``, ``unexplored_left_m2``: ``explore/policy/reachable_unknown.py``);
- ``NAME.png``: the map with each start as a dot coloured by its coverage (red 0 % .. green 100 %),
  a black cross on a false stop ("all rooms explored" below ``--false-below``) and a black ring on
  any other termination than "all rooms explored";
- a summary line per map (printed, and in ``summary.md``): min / median coverage, the count of each
  termination, the false stops, the episodes whose fallback fired.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import numpy as np

from experiments._episodes import episode_dirs, run_method, write_csv
from roomseg_jax import host_devices

FALSE_BELOW = 0.97   # "all rooms explored" below this coverage is a false stop (issue 40's figure)


def map_args(arg: str) -> tuple[str, list[str]]:
    """(name, map options of roomseg run), as ``table2_exploration.resolve_map``."""
    from experiments.table2_exploration import resolve_map
    return resolve_map(arg)


def sweep_starts(args: list[str], k: int, seed: int, scratch: Path):
    """(starts float32[k, 3] (row, col, heading), SceneInfo): ``spread_starts`` on the map of the
    ``roomseg run`` map options ``args``, loaded and checked as ``roomseg run`` does."""
    from roomseg_jax.cli import build_parser
    from roomseg_jax.commands.run import prepare
    from roomseg_jax.sim.scene import CELL_M
    from roomseg_jax.sim.starts import spread_starts
    ns = build_parser("run").parse_args(["run", *args, "--starts", "1", "--seed", str(seed), "--out", str(scratch)])
    _, info, _, config = prepare(ns)
    return spread_starts(info.passable, k, seed, radius_cells=config.env.robot_radius_m / CELL_M), info


def start_options(starts: np.ndarray, frame) -> list[str]:
    """``--start X,Y,THETA`` per start (map metres, radians)."""
    out = []
    for r, c, h in np.asarray(starts, np.float64):
        x, y = frame.to_xy([r, c])
        out += ["--start", f"{x:.4f},{y:.4f},{h:.4f}"]
    return out


def rows_of(run_dir: Path, starts: np.ndarray, frame) -> list[dict]:
    """One CSV row per finished episode (episode k = start k)."""
    import json
    rows = []
    for d in episode_dirs(run_dir):
        m = json.loads((d / "metrics.json").read_text())
        k = int(m["episode"])
        r, c, h = (float(v) for v in starts[k])
        x, y = frame.to_xy([r, c])
        row = dict(start=k, row=round(r, 2), col=round(c, 2), x_m=x, y_m=y, heading=round(h, 4),
                   coverage=round(float(m["coverage_ratio"]), 5), termination=m["termination"],
                   steps=int(m["steps"]), wall_s=round(float(m["wall_s"]), 2))
        for key in ("precision", "recall"):
            if key in m:
                row[key] = round(float(m[key]), 5)
        row.update(stop_fallbacks=int(m.get("stop_fallbacks", 0)), mouth_goals=int(m.get("mouth_goals", 0)),
                   fallback_fired=int(m.get("stop_fallbacks", 0) > 0),
                   unexplored_left_m2=float(m.get("unexplored_left_m2", 0.0)))
        rows.append(row)
    return sorted(rows, key=lambda r: r["start"])


def false_stop(row: dict, below: float = FALSE_BELOW) -> bool:
    return row["termination"] == "all rooms explored" and row["coverage"] < below


def summary_line(name: str, rows: list[dict], expected: int, below: float = FALSE_BELOW) -> str:
    """min / median coverage, the count of each termination, false stops, fallbacks fired."""
    if not rows:
        return f"{name}: no episode finished (0 / {expected})"
    cov = np.array([r["coverage"] for r in rows])
    terms: dict[str, int] = {}
    for r in rows:
        terms[r["termination"]] = terms.get(r["termination"], 0) + 1
    t = ", ".join(f"{k}: {v}" for k, v in sorted(terms.items()))
    return (f"{name}: {len(rows)} / {expected} episodes, coverage min {100 * cov.min():.1f} % median "
            f"{100 * np.median(cov):.1f} %; {t}; false stops (\"all rooms explored\" < {100 * below:.0f} %): "
            f"{sum(false_stop(r, below) for r in rows)}; fallback fired: {sum(r['fallback_fired'] for r in rows)}")


def picture(passable: np.ndarray, rows: list[dict], path: Path, below: float = FALSE_BELOW) -> None:
    """The map (free white, the rest grey) with a dot per start coloured by its coverage; a black cross
    on a false stop, a black ring on any termination other than "all rooms explored"."""
    import cv2
    img = np.where(np.asarray(passable, bool)[..., None], 255, 150).astype(np.uint8).repeat(3, 2)
    scale = max(1, int(round(800 / max(img.shape[:2]))))
    img = cv2.resize(img, (img.shape[1] * scale, img.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
    rad = max(4, 6 * scale // 2)
    for r in rows:
        p = (int(r["col"] * scale), int(r["row"] * scale))
        g = float(np.clip(r["coverage"], 0.0, 1.0))
        cv2.circle(img, p, rad, (0, int(255 * g), int(255 * (1 - g))), -1)   # BGR: red -> green
        if false_stop(r, below):
            cv2.line(img, (p[0] - 2 * rad, p[1] - 2 * rad), (p[0] + 2 * rad, p[1] + 2 * rad), (0, 0, 0), 2)
            cv2.line(img, (p[0] - 2 * rad, p[1] + 2 * rad), (p[0] + 2 * rad, p[1] - 2 * rad), (0, 0, 0), 2)
        elif r["termination"] != "all rooms explored":
            cv2.circle(img, p, 2 * rad, (0, 0, 0), 2)
        cv2.putText(img, str(r["start"]), (p[0] + rad + 2, p[1] - rad), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)


def sweep_map(arg: str, k: int, seed: int, method: str, runs: Path, out: Path, batch: int, extra=(),
              below: float = FALSE_BELOW, run: bool = True) -> str:
    """One map's sweep: run (resuming; ``run`` False: only the episodes already there), then its
    CSV, picture and summary line (returned)."""
    name, args = map_args(arg)
    run_dir = runs / f"{name}_{method}"
    starts, info = sweep_starts(args, k, seed, run_dir)
    if run:
        run_method(method, args, k, seed, run_dir, extra=[*start_options(starts, info.frame), "--batch", str(batch),
                                                          "--quiet", *extra])
    rows = rows_of(run_dir, starts, info.frame)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / f"{name}.csv")
    picture(info.passable[:info.crop[0], :info.crop[1]], rows, out / f"{name}.png", below)
    return summary_line(name, rows, k, below)


def main(argv=None) -> int:
    host_devices.configure()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", nargs="+", required=True)
    ap.add_argument("--starts", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", default="ours", choices=["ours", "wfd", "ffd"])
    ap.add_argument("--runs", type=Path, default=Path("runs/start_sweep"))
    ap.add_argument("--out", type=Path, default=Path("results/start_sweep"))
    ap.add_argument("--batch", type=int, default=8, help="episodes per device batch")
    ap.add_argument("--false-below", type=float, default=FALSE_BELOW)
    ap.add_argument("--run-arg", action="append", default=[], help="extra argument for roomseg run (repeatable)")
    ap.add_argument("--no-run", action="store_true",
                    help="no episode run: the CSVs, pictures and summaries of the episodes already under --runs")
    a = ap.parse_args(argv)
    lines = []
    for m in a.maps:
        line = sweep_map(m, a.starts, a.seed, a.method, a.runs, a.out, a.batch, a.run_arg, a.false_below,
                         run=not a.no_run)
        print(line, flush=True)
        lines.append(line)
        # written after every map: a killed sweep keeps the summaries of the maps it finished
        command = "python -m experiments.start_sweep " + " ".join(shlex.quote(x) for x in (argv or sys.argv[1:]))
        (a.out / "summary.md").write_text(f"`{command}` (method {a.method}, seed {a.seed})\n\n"
                                          + "\n".join(f"- {x}" for x in lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
