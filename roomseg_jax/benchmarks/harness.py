"""One benchmark harness (after brax's test_utils.benchmark): compile time and run time apart.

Every benchmark compares the project with its reference *in the same run* and reports the ratio.
"""

from __future__ import annotations

import dataclasses
import platform
import time
from typing import Any, Callable, Sequence

import jax


@dataclasses.dataclass
class Row:
    """One line of a benchmark table. Times are per item (map, frame, ray set ...) in milliseconds."""

    name: str            # what was measured, e.g. "geodesic_distance 480x480"
    batch: int           # items per call
    ours_ms: float       # project, per item, steady state
    ref_ms: float        # reference, per item, same run
    reference: str       # what the reference is
    compile_s: float = 0.0
    target: str = ""     # the figure the issue asks for, e.g. ">= 5x"

    @property
    def ratio(self) -> float:
        return self.ref_ms / self.ours_ms if self.ours_ms > 0 else float("inf")


def time_jax(fn: Callable, *args: Any, reps: int = 5) -> tuple[float, float]:
    """Returns (compile + first call seconds, mean steady-state seconds per call)."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(reps):
        jax.block_until_ready(fn(*args))
    return first, (time.perf_counter() - t0) / reps


def best_time(fn: Callable[[], Any], reps: int) -> float:
    """Best wall seconds of ``reps`` calls of ``fn()`` (its result is blocked on)."""
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def time_host(fn: Callable, *args: Any, reps: int = 3) -> float:
    """Mean seconds per call of a host (NumPy / SciPy / Python) function."""
    t0 = time.perf_counter()
    for _ in range(reps):
        fn(*args)
    return (time.perf_counter() - t0) / reps


def machine() -> str:
    import os
    dev = jax.devices()[0]
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__} on {dev.platform}:{dev.device_kind}"


def format_table(rows: Sequence[Row]) -> str:
    head = "| benchmark | batch | ours ms/item | reference ms/item | reference | ratio | target | compile s |"
    sep = "|---|---:|---:|---:|---|---:|---|---:|"
    lines = [head, sep]
    for r in rows:
        lines.append(f"| {r.name} | {r.batch} | {r.ours_ms:.3f} | {r.ref_ms:.3f} | {r.reference} | "
                     f"{r.ratio:.1f}x | {r.target} | {r.compile_s:.2f} |")
    return "\n".join(lines)
