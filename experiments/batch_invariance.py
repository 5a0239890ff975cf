"""Issue 18's figure: the demo's episodes are the same, bit for bit, at every batch size.

``python -m experiments.batch_invariance [--batches 1 2 5 16 20] [--out DIR]`` runs the embedded
demo suite (5 procedural apartments x 4 starts, the paper's detector doors: ``roomseg demo``'s
defaults) once per batch size into ``DIR/batch_<b>/`` and compares every episode's labels.npy,
topology.json, trajectory.json, coverage.json and metrics.json (without the wall time) with the
first batch size's. Prints a table and writes ``results/batch_invariance.md``. Not part of CI
(about 10 minutes per batch size on the 2-core CPU); ``tests/test_batch_invariance.py`` is the
small version that is.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import time
from pathlib import Path

COMPARED = ("labels.npy", "topology.json", "trajectory.json", "coverage.json", "metrics.json")


def episode_digest(folder: Path) -> dict[str, str]:
    """{file: sha256} of one episode's compared outputs (metrics without ``wall_s``)."""
    out = {}
    for name in COMPARED:
        data = (folder / name).read_bytes()
        if name == "metrics.json":
            m = json.loads(data)
            m.pop("wall_s", None)
            data = json.dumps(m, sort_keys=True).encode()
        out[name] = hashlib.sha256(data).hexdigest()
    return out


def run_suite(out: Path, batch: int) -> float:
    """Runs the demo suite at device batch ``batch`` into ``out``; returns the wall seconds."""
    from roomseg_jax.config import Config
    from roomseg_jax.suites import DEMO_SEEDS, DEMO_STARTS, apartment_suite
    from roomseg_jax.methods import run_batches
    scenes, infos, specs = apartment_suite(len(DEMO_SEEDS), DEMO_STARTS)
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    run_batches(scenes, infos, specs, Config(), out, batch=batch, seed=0)
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[20, 16, 5, 2, 1])
    ap.add_argument("--out", type=Path, default=Path("runs/batch_invariance"))
    ap.add_argument("--results", type=Path, default=Path("results/batch_invariance.md"))
    args = ap.parse_args(argv)
    rows, ref = [], None
    for b in args.batches:
        folder = args.out / f"batch_{b}"
        wall = run_suite(folder, b)
        digests = {p.name: episode_digest(p) for p in sorted(folder.glob("episode_*"))}
        ref = ref or digests
        differ = sorted(f"{ep}/{name}" for ep in set(ref) | set(digests)
                        for name in COMPARED if ref.get(ep, {}).get(name) != digests.get(ep, {}).get(name))
        rows.append((b, len(digests), len(differ), wall, differ[:5]))
        print(f"batch {b:3d}: {len(digests)} episodes, {len(differ)} files differ from batch {args.batches[0]} "
              f"({wall:.0f} s)", flush=True)
    lines = ["# Batch invariance (issue 18)", "",
             f"`python -m experiments.batch_invariance --batches {' '.join(map(str, args.batches))}` on "
             f"{platform.node() or 'this machine'} ({platform.processor() or platform.machine()}), "
             f"{time.strftime('%Y-%m-%d')}: the demo suite (apartments 11-15 x 4 starts, detector doors), every "
             "episode's labels.npy, topology.json, trajectory.json, coverage.json and metrics.json (without "
             f"wall_s) against batch {args.batches[0]}.", "",
             "| batch | episodes | files that differ | wall s |", "|---|---|---|---|"]
    lines += [f"| {b} | {n} | {d}{' (' + ', '.join(ex) + ')' if ex else ''} | {w:.0f} |" for b, n, d, w, ex in rows]
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.results}")
    return 0 if all(d == 0 for _, _, d, _, _ in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
