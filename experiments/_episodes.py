"""Shared by the exploration experiments: run episodes through ``roomseg run`` and read their outputs back.

Runs go through the CLI CONTRACT (docs/ARCHITECTURE.md) ``roomseg run --method M --map MAP
--starts K --seed S --out DIR [--set KEY=VALUE]``; each episode leaves ``DIR/episode_<k>/metrics.json`` (steps, wall_s,
coverage_ratio, coverage_m2, termination, and precision / recall with ``--gt``) and
``coverage.json`` (steps, ratio, area_m2 after every scan). Runs resume: finished episodes are kept.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

EXPLORATION_METHODS = ("ours", "wfd", "ffd")


def run_method(method: str, map_args, starts: int, seed: int, out_dir: Path, extra=(),
               overrides: dict | None = None) -> Path:
    """``roomseg run --method M MAP_ARGS --starts K --seed S --out DIR [extra] [--set KEY=VALUE ...]``;
    returns out_dir.

    ``map_args``: the map options, e.g. ``["--map", "A.png", "--furniture", "A_furnitures.png", "--gt", "A_gt.png"]``
    (a plain string is taken as ``--map`` alone). ``overrides`` {key: value}: configuration keys of
    ``roomseg_jax.explore.config.Config`` (dotted, e.g. ``frontier.eps_cells``, or a bare name held by
    one section), passed as ``--set``.
    """
    if method not in EXPLORATION_METHODS:
        raise ValueError(f"unknown exploration method {method!r}; expected one of {EXPLORATION_METHODS}")
    map_args = ["--map", map_args] if isinstance(map_args, (str, Path)) else list(map_args)
    sets = [a for k, v in (overrides or {}).items() for a in ("--set", f"{k}={_yaml_scalar(v)}")]
    argv = ["run", "--method", method, *map(str, map_args), "--starts", str(starts), "--seed", str(seed),
            "--out", str(out_dir), *map(str, extra), *sets]
    from roomseg_jax.cli import main as roomseg
    rc = roomseg(argv)
    if rc != 0:
        raise RuntimeError(f"roomseg {' '.join(argv)} exited with {rc}")
    return Path(out_dir)


def check_overrides(settings: list[dict]) -> None:
    """Every key and value of every setting checked against the configuration tree (before any run)."""
    from roomseg_jax.explore.config import Config
    for s in settings:
        Config().replace(s)


def _yaml_scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return "null" if v is None else str(v)


def episode_dirs(run_dir: Path) -> list[Path]:
    """The finished episode folders ``episode_<k>`` (with a metrics.json) of a run, by k."""
    found = []
    for d in Path(run_dir).glob("episode_*"):
        k = d.name[len("episode_"):]
        if d.is_dir() and k.isdigit() and (d / "metrics.json").is_file():
            found.append((int(k), d))
    return [d for _, d in sorted(found)]


def load_episodes(run_dir: Path) -> list[dict]:
    """Every finished episode of a run: its metrics.json, plus ``coverage`` (the coverage.json dict) if present."""
    run_dir = Path(run_dir)
    eps = []
    for d in episode_dirs(run_dir):
        m = json.loads((d / "metrics.json").read_text())
        if (d / "coverage.json").is_file():
            m["coverage"] = json.loads((d / "coverage.json").read_text())
        eps.append(m)
    if not eps:
        raise FileNotFoundError(f"no finished episode (episode_<k>/metrics.json) under {run_dir}")
    return eps


def mean_std(values) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for one value); NaN-free: raises on an empty list."""
    v = np.asarray([float(x) for x in values], np.float64)
    if v.size == 0:
        raise ValueError("mean_std of no values")
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def coverage_curves(episodes: list[dict], step_grid: np.ndarray) -> np.ndarray:
    """float[E, T] coverage ratio of each episode at each step of ``step_grid`` (held after its last scan, 0 before the first)."""
    out = np.zeros((len(episodes), len(step_grid)))
    for i, ep in enumerate(episodes):
        cov = ep.get("coverage")
        if not cov or not cov.get("steps"):
            raise ValueError(f"episode {ep.get('episode')} has no coverage.json curve")
        steps, ratio = np.asarray(cov["steps"], np.float64), np.asarray(cov["ratio"], np.float64)
        idx = np.searchsorted(steps, step_grid, side="right") - 1
        out[i] = np.where(idx >= 0, ratio[np.clip(idx, 0, None)], 0.0)
    return out


def confidence_band(curves: np.ndarray, z: float = 1.96) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, low, high) per column of ``curves`` float[E, T]: mean +- z x standard error."""
    mean = curves.mean(0)
    sem = curves.std(0, ddof=1) / math.sqrt(curves.shape[0]) if curves.shape[0] > 1 else np.zeros_like(mean)
    return mean, mean - z * sem, mean + z * sem


def write_csv(rows: list[dict], path) -> None:
    """Rows as a CSV at ``path``; the columns are every key seen, in first-seen order."""
    import csv
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        w.writeheader()
        w.writerows(rows)


def add_exploration_arguments(ap, quick_help: str = "") -> None:
    """The options shared by table2 and fig4 (fig4 reuses table2's episodes: same ``--runs``)."""
    ap.add_argument("--maps", nargs="+")
    ap.add_argument("--methods", nargs="+", choices=EXPLORATION_METHODS, default=list(EXPLORATION_METHODS))
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=Path, default=Path("runs/table2"), help="episode outputs (resumable)")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--quick", action="store_true", help=f"smoke configuration: {quick_help}")
    ap.add_argument("--run-arg", action="append", default=[], help="extra argument for roomseg run (repeatable)")
