"""Measured comparison of the two heads with the same data and budget: ``python -m detector.compare_heads``.

Trains the CenterNet head and the DETR-style set predictor (``detector.model``) with the same
backbone width, images, epochs and seed, and prints AP50 of both classes on held-out images.
``--data toy`` uses drawn rectangles (64 x 64, seconds); ``--data rendered`` a small rendered subset
(train scenes -> val scenes). Writes ``--out`` (JSON) if given.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from detector import DoorDetector
from detector.boxes import average_precision
from detector.fit import fit
from detector.model import ModelConfig


def _data(kind: str):
    if kind == "toy":
        from detector.toy import toy_views
        tr, te = toy_views(600, 0), toy_views(200, 1)
        return tr, (te[0], te[1], te[2], None)
    from detector.dataset import SPLIT_SEEDS, build_split
    tr = build_split(SPLIT_SEEDS["train"][:8], 50)
    te = build_split(SPLIT_SEEDS["val"], 50)
    return (tr.images, tr.boxes, tr.labels), (te.images, te.boxes, te.labels, te.ignore)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", choices=["toy", "rendered"], default="toy")
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--width", type=int, default=16)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(2)
    (xi, xb, xl), (ti, tb, tl, tig) = _data(args.data)
    hw = tuple(xi.shape[1:3])
    rows = {}
    for kind, lr in (("centernet", 3e-3), ("detr", 1e-3)):
        cfg = ModelConfig(kind=kind, width=args.width)
        t0 = time.perf_counter()
        model = fit(xi, xb, xl, cfg, epochs=args.epochs, seed=0, lr=lr, log=lambda *_: None)
        dets = DoorDetector(model, cfg, hw).detect(ti, min_score=0.01)
        rows[kind] = {"ap50_open": round(average_precision(dets, tb, tl, 0, 0.5, tig), 4),
                      "ap50_closed": round(average_precision(dets, tb, tl, 1, 0.5, tig), 4),
                      "train_s": round(time.perf_counter() - t0, 1), "lr": lr}
        print(kind, rows[kind], flush=True)
    result = {"data": args.data, "epochs": args.epochs, "width": args.width, "train_images": len(xi),
              "test_images": len(ti), "image_hw": list(hw), "heads": rows}
    if args.out:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
