"""The passage rule on procedural scenes' wall-only maps (development data): precision / recall.

    python -m experiments.passages_procedural [--kind apartment|office] [--seeds 101-160] [--clutter 0.3]
                                              [--set NAME=VALUE ...]

An idealised wall-only map: every cell whose occupied interval reaches 1.5 m (walls, tall
furniture, closed door leaves, and the lintels above open doors) blocks; open-plan openings (no
frame) and the floor under low furniture do not. The closed lintels stand in for perfect doors:
the robot's own wall map (``sim.env``, the 0.25-1.5 m band of the frame's top rows) leaves
doorways open and relies on the door pipeline for them. Cutting this map at its passages
(``baselines.passages.segment``) is the active method's final labels with perfect doors and a
complete map: the passage rule alone, against the scene's ground-truth rooms (scored on the
robot-passable cells, where the ground truth has rooms: the episodes' labels hold those). ``--set`` takes
fields of ``roomseg_jax.explore.rooms.passages.PassageParams``. Default seeds are development seeds
(not the demo 11-15, the suite 300-309, Table II 700s or the learned baseline's 7000s).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from roomseg_jax.baselines.passages import segment
from roomseg_jax.config import parse_value
from roomseg_jax.kernels.projection import BAND_EDGES_M
from roomseg_jax.metrics import segmentation_scores


def wall_only(scene) -> tuple[np.ndarray, np.ndarray]:
    """(open bool[H, W]: in the scene and nothing at or above the upper band's edge, gt int32[H, W])."""
    top, valid = np.asarray(scene.top_m), np.asarray(scene.valid, bool)
    return valid & ~(top >= BAND_EDGES_M[1]), np.asarray(scene.room, np.int32)


def seeds_of(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def main(argv=None) -> int:
    from roomseg_jax.sim.maps_io import scene_from_spec
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", choices=["apartment", "office"], default="apartment")
    ap.add_argument("--seeds", default="101-160", help="e.g. 101-160 or 101,105,120-130")
    ap.add_argument("--clutter", type=float, default=0.3)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="params")
    ap.add_argument("--verbose", action="store_true", help="one line per scene")
    args = ap.parse_args(argv)
    params = {k: parse_value(v) for k, _, v in (p.partition("=") for p in args.params)}
    p, r, found, true = [], [], [], []
    for seed in seeds_of(args.seeds):
        spec = f"procedural:{args.kind}:seed={seed}:clutter={args.clutter}"
        free, gt = wall_only(scene_from_spec(spec))
        s = segmentation_scores(np.where(gt > 0, segment(free, **params), 0), gt)
        p.append(s["precision"]), r.append(s["recall"]), found.append(s["n_segments"]), true.append(s["n_rooms"])
        if args.verbose:
            print(f"{seed:5d} P {100 * s['precision']:5.1f} R {100 * s['recall']:5.1f}  "
                  f"segments {s['n_segments']:3d} rooms {s['n_rooms']:3d}")
    n = len(p)
    print(f"{args.kind} x {n} (clutter {args.clutter}) {params or 'defaults'}: P {100 * np.mean(p):.1f} "
          f"R {100 * np.mean(r):.1f}  P<90: {sum(x < 0.9 for x in p)}  R<90: {sum(x < 0.9 for x in r)}  "
          f"segments {sum(found)} / rooms {sum(true)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
