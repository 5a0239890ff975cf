"""Ray backend overhead: one sweep (8 settings x 4 episodes) run locally and on a local Ray, same outputs?

    python -m experiments.ray_overhead [--map procedural:apartment:seed=105] [--starts 4] [--max-steps 40]
                                       [--ray-cpus 2] [--batch 4] [--runs runs/ray_overhead] [--out results]

The sweep is ``experiments.sweep``'s (``active_rows``) over 8 settings of host-side keys
(``frontier.w_size`` x ``policy.max_escapes``, so that every setting runs the same compiled programs),
on one small procedural apartment, ray-gap doors, a short step budget. First a warm-up ``roomseg run``
in a subprocess fills the persistent compilation cache, so that both arms start from a process that
has compiled nothing and loads its programs from the cache. Then the local arm (``--backend local``:
the 8 runs one after another in this process) and the Ray arm (``--backend ray``: every run's batches
as Ray tasks, all in flight on a local Ray with ``--ray-cpus`` CPUs; its start-up timed apart). Prints
and writes (``OUT/ray_overhead.md``) the wall time per episode of each arm, the ratio, and whether the
episodes' labels.npy / topology.json / trajectory.json hash the same in both arms.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import platform
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

GRID = ["frontier.w_size=0,1,2,3", "policy.max_escapes=1,3"]
HASHED = ("labels.npy", "topology.json", "trajectory.json")


def episode_hashes(run_dir: Path) -> dict:
    """{(run folder relative to the arm, episode, file): sha256} of every finished episode."""
    found = {}
    for m in sorted(Path(run_dir).rglob("episode_*/metrics.json")):
        d = m.parent
        run = str(d.parent.relative_to(run_dir))
        for name in HASHED:
            found[(run, d.name, name)] = hashlib.sha256((d / name).read_bytes()).hexdigest()
    return found


def runner_seconds(run_dir: Path) -> tuple[float, float]:
    """(seconds inside the runners, of which compile) summed over the run folders' time splits."""
    wall = comp = 0.0
    for s in Path(run_dir).rglob("summary.json"):
        for split in json.loads(s.read_text()).get("time_split", []):
            wall += float(split.get("wall_s", 0.0))
            comp += float(split.get("compile", {}).get("seconds", 0.0))
    return wall, comp


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", default="procedural:apartment:seed=105")
    ap.add_argument("--method", default="ours")
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=40)
    ap.add_argument("--door-source", default="rays")
    ap.add_argument("--batch", type=int, default=4, help="roomseg run --batch (4: one task per setting)")
    ap.add_argument("--ray-cpus", type=int, default=2)
    ap.add_argument("--runs", type=Path, default=Path("runs/ray_overhead"))
    ap.add_argument("--out", type=Path, default=Path("results"))
    args = ap.parse_args(argv)
    from experiments.sweep import active_rows, parse_grid
    from roomseg_jax.backends import check_backend
    try:
        check_backend("ray", num_cpus=args.ray_cpus)
    except ValueError as e:
        print(f"ray_overhead: {e}", file=sys.stderr)
        return 2
    settings = parse_grid(GRID)
    extra = ["--max-steps", str(args.max_steps), "--batch", str(args.batch)]
    if args.method == "ours":
        extra += ["--door-source", args.door_source]
    shutil.rmtree(args.runs, ignore_errors=True)
    args.runs.mkdir(parents=True)

    # warm-up in another process: the persistent cache holds every program afterwards
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "roomseg_jax.cli", "run", "--method", args.method, "--map", args.map,
                    "--starts", str(args.starts), "--seed", str(args.seed), "--out", str(args.runs / "warmup"),
                    "--quiet", *extra], check=True, stdout=subprocess.DEVNULL)
    warm = time.perf_counter() - t

    arms = {}
    for arm in ("local", "ray"):
        log = args.runs / f"{arm}.log"
        with open(log, "w") as f, contextlib.redirect_stdout(f):
            t_init = 0.0
            if arm == "ray":
                from roomseg_jax.backends import ray_backend
                t = time.perf_counter()
                ray_backend.init(num_cpus=args.ray_cpus)
                t_init = time.perf_counter() - t
            t = time.perf_counter()
            active_rows(args.method, settings, [args.map], args.starts, args.seed, args.runs / arm, extra, arm)
            wall = time.perf_counter() - t
        inside, comp = runner_seconds(args.runs / arm)
        arms[arm] = dict(wall=wall, init=t_init, inside=inside, compile=comp, hashes=episode_hashes(args.runs / arm))
        print(f"{arm}: {wall:.1f} s (+ {t_init:.1f} s Ray start-up)" if arm == "ray" else f"{arm}: {wall:.1f} s",
              file=sys.stderr)

    n = len(settings) * args.starts
    loc, ray = arms["local"], arms["ray"]
    same = loc["hashes"] == ray["hashes"] and len(loc["hashes"]) == n * len(HASHED)
    rows = [("local (this process)", loc["wall"], loc), (f"ray ({args.ray_cpus} CPUs, tasks)", ray["wall"], ray),
            ("ray incl. Ray start-up", ray["wall"] + ray["init"], ray)]
    command = ("python -m experiments.ray_overhead " + shlex.join(argv)).strip()
    lines = ["# Ray backend overhead", "",
             f"Command: `{command}`  ",
             f"{len(settings)} settings ({' x '.join(GRID)}) x {args.starts} episodes = {n} episodes on "
             f"`{args.map}`, method {args.method}, `{' '.join(extra)}`, seed {args.seed}. "
             f"Warm-up run (fills the compilation cache): {warm:.1f} s. "
             f"Machine: {platform.node()}, {platform.machine()}, Python {platform.python_version()}.", "",
             "| arm | wall s | wall s / episode | vs local | in the runners s / episode | of which compile s |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, wall, a in rows:
        lines.append(f"| {name} | {wall:.1f} | {wall / n:.2f} | {wall / loc['wall']:.3f} | {a['inside'] / n:.2f} | "
                     f"{a['compile'] / n:.2f} |")
    lines += ["", f"Outputs (labels.npy, topology.json, trajectory.json of all {n} episodes): "
              + ("**identical** (sha256)" if same else
                 f"**differ** ({sum(loc['hashes'].get(k) != v for k, v in ray['hashes'].items())} files of "
                 f"{len(ray['hashes'])}; local has {len(loc['hashes'])})"),
              f"Overhead per episode (ray / local - 1): {100 * (ray['wall'] / loc['wall'] - 1):+.1f} % "
              f"({100 * ((ray['wall'] + ray['init']) / loc['wall'] - 1):+.1f} % with Ray's start-up)."]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ray_overhead.md").write_text(text)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
