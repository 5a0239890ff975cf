"""Scripts that reproduce the paper's tables and figures, run sweeps and benchmarks."""
