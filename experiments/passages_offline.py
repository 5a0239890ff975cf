"""The passage rule on the complete real maps (development data): per-map precision / recall.

    python -m experiments.passages_offline [--variant plain|furnished] [--maps NAME ...] [--set NAME=VALUE ...]

``plain`` (NAME.png) stands in for the active method's wall-only map (furniture does not reach the
upper band); ``furnished`` is what an offline segmenter of a furnished map sees. ``--set`` takes
fields of ``roomseg_jax.explore.rooms.passages.PassageParams`` (metres). Prints one line per map and the
mean; used to choose the rule's defaults (docs/DECISIONS.md, "Passages").
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from roomseg_jax import shared_data
from roomseg_jax.baselines._maps import free_mask, read_gray
from roomseg_jax.baselines.passages import segment
from roomseg_jax.config import parse_value
from roomseg_jax.metrics import ipa_gt_labels, segmentation_scores

MAPS = ("NLB", "lab_a_scan", "lab_b_scan", "lab_c_scan", "lab_f_scan", "lab_ipa", "office_a", "office_b",
        "office_c", "office_d", "office_f", "office_g", "office_i")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=["plain", "furnished"], default="plain")
    ap.add_argument("--maps", nargs="+", default=list(MAPS))
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="params")
    args = ap.parse_args(argv)
    d = shared_data.ipa_maps_dir()
    if d is None:
        print(f"passages_offline: {shared_data.missing_message()}", file=sys.stderr)
        return 2
    params = {k: parse_value(v) for k, _, v in (p.partition("=") for p in args.params)}
    p, r = [], []
    for m in args.maps:
        gt = ipa_gt_labels(read_gray(d / f"{m}_gt_segmentation.png"))
        free = free_mask(read_gray(d / (f"{m}.png" if args.variant == "plain" else f"{m}_furnitures.png")))
        t = time.perf_counter()
        s = segmentation_scores(segment(free, 0.05, **params), gt)
        p.append(s["precision"]), r.append(s["recall"])
        print(f"{m:12s} P {100 * s['precision']:5.1f} R {100 * s['recall']:5.1f}  segments {s['n_segments']:3d} "
              f"rooms {s['n_rooms']:3d}  {time.perf_counter() - t:.1f} s")
    print(f"mean ({args.variant}, {len(args.maps)} maps): P {100 * np.mean(p):.1f} R {100 * np.mean(r):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
