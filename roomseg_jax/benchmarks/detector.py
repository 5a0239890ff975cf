"""Door detector inference: 8 agents x 12 views of 128x128 in one batch vs one view per call.

Target (issue #4): >= 150 images/s at batch 96 on the 2-core CPU. The reference is the same model
called once per view, as the original ran its DETR (and what a per-agent, per-step loop would do).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from roomseg_jax.benchmarks.harness import Row


def _time(fn, reps: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def run(quick: bool = False) -> list[Row]:
    import detector
    torch.set_num_threads(2)
    det = detector.load()
    n = 96
    images = np.random.default_rng(0).integers(0, 256, (n, 128, 128, 3), dtype=np.uint8)
    batched = _time(lambda: det.detect(images), reps=2 if quick else 5)
    k = 8 if quick else 24
    single = _time(lambda: [det.detect(images[i:i + 1]) for i in range(k)], reps=1) / k
    ours_ms = 1e3 * batched / n
    return [Row(name=f"detector 128x128 ({1e3 / ours_ms:.0f} images/s)", batch=n, ours_ms=ours_ms,
                ref_ms=1e3 * single, reference="same model, one view per call",
                target=">= 150 images/s (<= 6.67 ms/image)")]
