"""Statistics that tell a robot-built map from a cleaned one, to calibrate ``sim.robot_map`` (issue 41).

    python -m experiments.robot_map_stats [--maps NAME ...] [--variant plain|furnished] [--levels 0 1 2 3]
        [--seed 0] [--ros MAP.yaml ...] [--picture PNG]

For each map (default: fold A, ``experiments.folds``; lab_f_scan is its robot-built laser scan) and
level, on the plain (or furnished) map: the median length of the straight runs of the wall edge (m; short where
walls are ragged), speckle (obstacle blobs of at most 10 cells apart from the walls, per 100 m^2 of
free space), patches (blobs of 11-400 cells: unknown patches, furniture-sized shadows, per 100 m^2)
and raggedness (wall edge cells over those of the free space smoothed by a 5 x 5 median; 1 = straight
walls), all on the free mask (free >= 250: what every segmenter reads). ``--ros`` adds robot-built
maps saved by map_server (YAML + image, resampled to 0.05 m, cropped to their free space), the
references to compare with; they are development data, never committed. ``--picture`` writes one
crop per level of the first map side by side (small PNG).
Fold B maps are refused: the model is chosen without them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from experiments.folds import FOLD_A, FOLD_B
from roomseg_jax import shared_data
from roomseg_jax.baselines._maps import free_mask, read_gray
from roomseg_jax.sim.robot_map import degrade

CELL_M = 0.05
_FOUR = ndimage.generate_binary_structure(2, 1)


def _run_lengths(mask: np.ndarray) -> np.ndarray:
    """Lengths (cells) of the maximal row and column runs of ``mask``, runs of one cell excluded."""
    out = []
    for m in (mask, mask.T):
        d = np.diff(np.pad(m.astype(np.int8), ((0, 0), (1, 1))), axis=1)
        starts, stops = np.nonzero(d == 1), np.nonzero(d == -1)
        out.append(stops[1] - starts[1])
    lengths = np.concatenate(out)
    return lengths[lengths > 1]


def map_statistics(gray: np.ndarray) -> dict:
    """{run_m, speckle_per_100m2, patches_per_100m2, raggedness} of one gray map, on its free mask
    (what every segmenter reads, so ipa and trinary maps compare)."""
    free = free_mask(gray)
    edge = ~free & ndimage.binary_dilation(free, _FOUR)
    smooth = ndimage.median_filter(free.astype(np.uint8), size=5) > 0
    smooth_edge = ~smooth & ndimage.binary_dilation(smooth, _FOUR)
    blobs, n = ndimage.label(~free, np.ones((3, 3), bool))
    sizes = np.bincount(blobs.ravel(), minlength=n + 1)[1:]
    area = free.sum() * CELL_M ** 2 / 100
    return {"run_m": float(np.median(_run_lengths(edge))) * CELL_M,
            "speckle_per_100m2": float((sizes <= 10).sum()) / area,
            "patches_per_100m2": float(((sizes > 10) & (sizes <= 400)).sum()) / area,
            "raggedness": float(edge.sum()) / max(int(smooth_edge.sum()), 1)}


def _print(name: str, level, s: dict) -> None:
    print(f"{name:12s} {level!s:>5s}  {s['run_m']:5.2f}  {s['speckle_per_100m2']:13.1f}  "
          f"{s['patches_per_100m2']:13.1f}  {s['raggedness']:10.2f}")


def _ros_gray(path: Path) -> np.ndarray:
    """A map_server map as an ipa-style gray map at 0.05 m (254 free, 0 otherwise), cropped to its free space."""
    import yaml

    from roomseg_jax.sim.image_io import ros_free
    meta = yaml.safe_load(path.read_text())
    free = ros_free(read_gray(path.parent / meta["image"]), meta)
    k = int(round(float(meta["resolution"]) / CELL_M))
    free = np.kron(free, np.ones((k, k), bool)) if k > 1 else free
    rows, cols = np.nonzero(free)
    crop = free[max(rows.min() - 10, 0):rows.max() + 10, max(cols.min() - 10, 0):cols.max() + 10]
    return np.where(crop, 254, 0).astype(np.uint8)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="+", default=list(FOLD_A))
    ap.add_argument("--levels", nargs="+", type=int, default=[0, 1, 2, 3])
    ap.add_argument("--variant", choices=["plain", "furnished"], default="plain")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ros", nargs="+", type=Path, default=[], help="robot-built map_server maps to compare with")
    ap.add_argument("--picture", type=Path)
    args = ap.parse_args(argv)
    held_out = [m for m in args.maps if m in FOLD_B]
    if held_out:
        print(f"robot_map_stats: {held_out} are fold B maps (figures only); the model is calibrated on fold A",
              file=sys.stderr)
        return 2
    d = shared_data.ipa_maps_dir()
    if d is None:
        print(f"robot_map_stats: {shared_data.missing_message()}", file=sys.stderr)
        return 2
    print(f"{'map':12s} level  run_m  speckle/100m2  patches/100m2  raggedness")
    for path in args.ros:
        _print(path.stem, "robot", map_statistics(_ros_gray(path)))
    crops = []
    for i, m in enumerate(args.maps):
        plain = read_gray(d / f"{m}.png")
        free = free_mask(plain)
        furniture = free & ~free_mask(read_gray(d / f"{m}_furnitures.png"))
        for level in args.levels:
            out = degrade(free, level, args.seed, furniture=furniture)
            gray = out.furnished if args.variant == "furnished" else (out.plain if level else plain)
            s = map_statistics(gray)
            _print(m, level, s)
            if i == 0 and args.picture:
                h, w = gray.shape
                crops.append(gray[h // 2 - 150:h // 2 + 150, w // 2 - 200:w // 2 + 200])
    if args.picture and crops:
        args.picture.parent.mkdir(parents=True, exist_ok=True)
        sep = np.full((crops[0].shape[0], 6), 128, np.uint8)
        cv2.imwrite(str(args.picture), np.hstack([x for c in crops for x in (c, sep)][:-1]))
        print(f"wrote {args.picture}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
