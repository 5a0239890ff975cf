"""``roomseg segment``: offline room segmentation of a complete (or explored) ipa-style map.

CONTRACT (docs/ARCHITECTURE.md): ``roomseg segment --method morphological|distance|voronoi --map M.png --out DIR``
(also ``--method passages``: the project's door + passage rule, ``baselines.passages``)
writes ``DIR/labels.npy`` (int32, same shape as M, 0 = no room) and ``DIR/labels.png``. With ``--gt``
the scores against the ground truth (``roomseg_jax.metrics``) are printed and written to
``DIR/metrics.json``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

def add_arguments(p) -> None:
    from roomseg_jax.baselines.offline import SEGMENTER_NAMES
    p.add_argument("--method", required=True, choices=SEGMENTER_NAMES, help="offline segmenter")
    p.add_argument("--map", required=True, type=Path, help="ipa-style PNG map (free >= 250)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--gt", type=Path, help="ipa ground truth *_gt_segmentation.png: print and write scores")
    p.add_argument("--resolution", type=float, default=0.05, help="metres per pixel (default 0.05)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a segmenter parameter, e.g. --param upper_m2=60 (repeatable)")

def _parse_params(items: list[str]) -> dict:
    params = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--param expects NAME=VALUE, got {item!r}")
        try:
            params[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            raise ValueError(f"--param {name}: expected a number, got {value!r}") from None
    return params

def main(args) -> int:

    from roomseg_jax.baselines._maps import free_mask, read_gray, write_labels
    from roomseg_jax.baselines.offline import get_segmenter
    from roomseg_jax.metrics import ipa_gt_labels, segmentation_scores

    try:
        params = _parse_params(args.param)
        gray = read_gray(args.map)
        gt = None
        if args.gt is not None:
            gt = ipa_gt_labels(read_gray(args.gt))
            if gt.shape != gray.shape:
                raise ValueError(f"--gt {args.gt}: shape {gt.shape} differs from --map {args.map}: {gray.shape}")
        labels = get_segmenter(args.method)(free_mask(gray), args.resolution, **params)
    except (OSError, ValueError, TypeError) as err:
        print(f"roomseg segment: error: {err}", file=sys.stderr)
        return 2
    npy, png = write_labels(args.out, labels)
    print(f"{args.method}: {int(labels.max())} rooms -> {npy}, {png}")
    if gt is not None:
        scores = segmentation_scores(labels, gt)
        (Path(args.out) / "metrics.json").write_text(json.dumps(
            dict(method=args.method, map=str(args.map), gt=str(args.gt), params=params, **scores), indent=2))
        print(" ".join(f"{k}={100 * v:.1f}%" if isinstance(v, float) else f"{k}={v}" for k, v in scores.items()))
    return 0
