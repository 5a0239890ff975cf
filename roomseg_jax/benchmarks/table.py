"""Benchmarks of the project against its references, in the same run: ``python -m roomseg_jax.benchmarks.table``.

Prints a Markdown table (ours vs reference per item, ratio, target). ``--quick`` uses small sizes
(smoke test); ``--only NAME`` runs one case module of ``roomseg_jax.benchmarks``.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import sys

from roomseg_jax import host_devices
from roomseg_jax.benchmarks.harness import format_table, machine

CASES = ["geodesic", "wavefront", "raycast", "projection", "render", "env", "detector", "runner"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="small sizes, for a smoke test")
    ap.add_argument("--only", action="append", choices=CASES, help="run only these case modules")
    args = ap.parse_args(argv)
    host_devices.configure()   # before jax starts: a CPU's batch over two host devices
    rows = []
    for name in args.only or CASES:
        try:
            module = importlib.import_module(f"roomseg_jax.benchmarks.{name}")
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith("roomseg_jax.benchmarks"):
                print(f"[skip] {name}: no benchmark module yet", file=sys.stderr)
                continue
            raise
        print(f"[run] {name} ...", file=sys.stderr, flush=True)
        rows += module.run(quick=args.quick)
    print(f"Machine: {machine()}; date {datetime.date.today().isoformat()}; "
          f"command: python -m roomseg_jax.benchmarks.table{' --quick' if args.quick else ''}\n")
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
