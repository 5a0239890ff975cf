"""The passage rule on the complete real maps (development data): per-map precision / recall.

    python -m experiments.passages_offline [--variant plain|furnished] [--fold A|B|all | --maps NAME ...]
        [--robot L [--robot-seed N]] [--set NAME=VALUE ...]

``plain`` (NAME.png) stands in for the active method's wall-only map (furniture does not reach the
upper band); ``furnished`` is what an offline segmenter of a furnished map sees. ``--set`` takes
fields of ``roomseg_jax.explore.rooms.passages.PassageParams`` (metres). Prints one line per map and the
mean; used to choose the rule's defaults (docs/DECISIONS.md, "Passages") on fold A
(``experiments.folds``; fold B only for the figures, once). ``--robot L``: on the maps' robot-built
versions of level L (``sim.robot_map``).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from experiments.folds import maps_of
from experiments.table1_segmentation import map_data
from roomseg_jax import shared_data
from roomseg_jax.baselines._maps import free_mask
from roomseg_jax.baselines.passages import segment
from roomseg_jax.config import parse_value
from roomseg_jax.metrics import segmentation_scores


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=["plain", "furnished"], default="plain")
    ap.add_argument("--maps", nargs="+")
    ap.add_argument("--fold", choices=["A", "B", "all"], default="all")
    ap.add_argument("--robot", type=int, default=0, choices=range(4), metavar="L")
    ap.add_argument("--robot-seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="params")
    args = ap.parse_args(argv)
    d = shared_data.ipa_maps_dir()
    if d is None:
        print(f"passages_offline: {shared_data.missing_message()}", file=sys.stderr)
        return 2
    params = {k: parse_value(v) for k, _, v in (p.partition("=") for p in args.params)}
    p, r = [], []
    maps = args.maps or maps_of(args.fold)
    for m in maps:
        data = map_data(d, m, args.robot, args.robot_seed)
        gt, free = data["gt"], free_mask(data[args.variant])
        t = time.perf_counter()
        s = segmentation_scores(segment(free, 0.05, **params), gt)
        p.append(s["precision"]), r.append(s["recall"])
        print(f"{m:12s} P {100 * s['precision']:5.1f} R {100 * s['recall']:5.1f}  segments {s['n_segments']:3d} "
              f"rooms {s['n_rooms']:3d}  {time.perf_counter() - t:.1f} s")
    print(f"mean ({args.variant}, {len(maps)} maps): P {100 * np.mean(p):.1f} R {100 * np.mean(r):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
