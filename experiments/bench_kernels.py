"""``python -m experiments.bench_kernels``: the benchmark table (``roomseg_jax.benchmarks.table``), kept as
the command BENCHMARKS.md cites."""

import sys

from roomseg_jax.benchmarks.table import main

if __name__ == "__main__":
    sys.exit(main())
