"""Per-kernel benchmark cases: each module has run(quick: bool) -> list[roomseg_jax.benchmarks.harness.Row]."""
