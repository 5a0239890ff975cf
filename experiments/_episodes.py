"""Shared by the exploration experiments: run episodes through ``roomseg run`` and read their outputs back.

Runs go through the CLI CONTRACT (docs/ARCHITECTURE.md) ``roomseg run --method M --map MAP
--starts K --seed S --out DIR [--set KEY=VALUE]``; each episode leaves ``DIR/episode_<k>/metrics.json`` (steps, wall_s,
coverage_ratio, coverage_m2, termination, and precision / recall with ``--gt``) and
``coverage.json`` (steps, ratio, area_m2 after every scan). Runs resume: finished episodes are kept.

Backends (``roomseg_jax.backends``, :func:`run_many`): ``local`` runs the command lines one after
another; ``ray`` runs each as ``roomseg run ... --backend ray`` (its device batches as Ray tasks), all
of them in flight at once, so that the runs of a sweep share the cluster. Same batches, same seeds:
the same episode outputs as ``local``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

EXPLORATION_METHODS = ("ours", "wfd", "ffd", "learned")
DEFAULT_METHODS = ("ours", "wfd", "ffd")   # "learned" on request (--methods ... learned): its weights are barely trained


def run_argv(method: str, map_args, starts: int, seed: int, out_dir: Path, extra=(),
             overrides: dict | None = None) -> list[str]:
    """The ``roomseg`` command line of :func:`run_method` (``["run", "--method", M, ...]``)."""
    if method not in EXPLORATION_METHODS:
        raise ValueError(f"unknown exploration method {method!r}; expected one of {EXPLORATION_METHODS}")
    map_args = ["--map", map_args] if isinstance(map_args, (str, Path)) else list(map_args)
    sets = [a for k, v in (overrides or {}).items() for a in ("--set", f"{k}={_yaml_scalar(v)}")]
    return ["run", "--method", method, *map(str, map_args), "--starts", str(starts), "--seed", str(seed),
            "--out", str(out_dir), *map(str, extra), *sets]


def run_method(method: str, map_args, starts: int, seed: int, out_dir: Path, extra=(),
               overrides: dict | None = None, backend: str = "local", address: str | None = None,
               ray_cpus: int | None = None) -> Path:
    """``roomseg run --method M MAP_ARGS --starts K --seed S --out DIR [extra] [--set KEY=VALUE ...]``;
    returns out_dir.

    ``map_args``: the map options, e.g. ``["--map", "A.png", "--furniture", "A_furnitures.png", "--gt", "A_gt.png"]``
    (a plain string is taken as ``--map`` alone). ``overrides`` {key: value}: configuration keys of
    ``roomseg_jax.config.Config`` (dotted, e.g. ``frontier.eps_cells``, or a bare name held by
    one section), passed as ``--set``. ``backend`` / ``address`` / ``ray_cpus``: see :func:`run_many`.
    """
    run_many([run_argv(method, map_args, starts, seed, out_dir, extra, overrides)], backend, address, ray_cpus)
    return Path(out_dir)


def run_many(argvs: list[list[str]], backend: str = "local", address: str | None = None,
             ray_cpus: int | None = None) -> list[dict]:
    """Runs ``roomseg run`` command lines (``["run", ...]``, as :func:`run_argv` makes them) through
    the ``roomseg`` CLI in this process; returns ``[{"out", "wall_s"}]`` in their order.

    ``backend="local"``: one after another. ``backend="ray"``: each with ``--backend ray [--address
    ADDR]`` (one Ray task per device batch), all of them in flight together from driver threads, so
    that the batches of every run share the cluster (``address``) or the local Ray started here with
    ``ray_cpus`` CPUs. Each run checks its own inputs and writes its own folder, as ``roomseg run``
    does; a run that fails does not stop the others, and the first failure is raised once all ended."""
    import time

    from roomseg_jax.backends import check_backend
    from roomseg_jax.cli import main as roomseg
    check_backend(backend, address, ray_cpus)

    def one(argv):
        t0 = time.perf_counter()
        rc = roomseg(argv)
        if rc != 0:
            raise RuntimeError(f"roomseg {' '.join(argv)} exited with {rc}")
        return dict(out=Path(_out_of(argv)), wall_s=time.perf_counter() - t0)

    if backend == "local":
        return [one(argv) for argv in argvs]
    if not _run_takes("backend"):
        raise RuntimeError("this `roomseg run` has no --backend option: apply the commands/run.py change of "
                           "issue 16 item 4 (roomseg_jax.backends.run_episodes)")
    from concurrent.futures import ThreadPoolExecutor

    from roomseg_jax import compile_cache
    from roomseg_jax.backends import ray_backend
    # once, before the threads: the cache setting (cli.main repeats it per run; same folder, no switch)
    # and Ray itself (every run then joins the Ray initialised here)
    compile_cache.meter()
    compile_cache.enable(off=any(a == "--no-cache" for argv in argvs for a in argv))
    ray_backend.init(address, ray_cpus)
    import ray
    cpus = int(ray.cluster_resources().get("CPU", 1))
    # runs side by side: no progress bars of their own (they would garble one terminal)
    tail = ["--backend", "ray", *(["--address", address] if address else []),
            *(["--quiet"] if _run_takes("quiet") and len(argvs) > 1 else [])]
    with ThreadPoolExecutor(max_workers=max(1, min(len(argvs), 2 * cpus))) as pool:
        futures = [pool.submit(one, [*argv, *tail]) for argv in argvs]
    errors = [f.exception() for f in futures if f.exception() is not None]
    if errors:
        raise errors[0]
    return [f.result() for f in futures]


def _run_takes(option: str) -> bool:
    """Whether ``roomseg run`` has the option ``--OPTION`` (e.g. --backend, roomseg_jax.backends)."""
    from roomseg_jax.cli import build_parser
    ns, _ = build_parser("run").parse_known_args(["run", "--map", "m", "--out", "o"])
    return hasattr(ns, option.replace("-", "_"))


def _out_of(argv: list[str]) -> str:
    for i, a in enumerate(argv):
        if a == "--out":
            return argv[i + 1]
        if a.startswith("--out="):
            return a[len("--out="):]
    raise ValueError(f"no --out in {argv}")


def check_overrides(settings: list[dict]) -> None:
    """Every key and value of every setting checked against the configuration tree (before any run)."""
    from roomseg_jax.config import Config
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
    ap.add_argument("--methods", nargs="+", choices=EXPLORATION_METHODS, default=list(DEFAULT_METHODS))
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=Path, default=Path("runs/table2"), help="episode outputs (resumable)")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--quick", action="store_true", help=f"smoke configuration: {quick_help}")
    ap.add_argument("--run-arg", action="append", default=[], help="extra argument for roomseg run (repeatable)")


def add_backend_arguments(ap) -> None:
    """``--backend local|ray``, ``--address``, ``--ray-cpus`` (see :func:`run_many`)."""
    ap.add_argument("--backend", choices=["local", "ray"], default="local",
                    help="local: the runs one after another in this process (default); ray: the device batches "
                         "of all runs as Ray tasks side by side (pip install -e '.[ray]')")
    ap.add_argument("--address", default=None,
                    help="Ray cluster to join (auto, HOST:6379 or ray://HOST:10001); default: a local Ray "
                         "started for the run")
    ap.add_argument("--ray-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
