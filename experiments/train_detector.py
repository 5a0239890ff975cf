"""Train the door detector: ``python -m experiments.train_detector --seed 0`` (<= 45 min on 2 CPU cores).

1. render the train / val / test views from their scene seeds (``detector.dataset``; cached);
2. train the CenterNet head (``detector.fit``) with a fixed number of epochs (no wall-clock stop,
   so the same seed gives the same weights);
3. choose the inference settings on the validation views: mirror test on or off
   (``evaluate.choose_flip_test``) and the operating score (``evaluate.choose_accept_score``); and on
   the validation scan sequences the score from which a box is door evidence
   (``door_eval.choose_door_score``);
4. measure the test views (never seen in training) and write ``detector/weights/door_detector.pt``
   and ``manifest.json`` (data seeds, metrics, sha256; ``detector.load`` verifies the checksum).

``--kind detr`` trains the DETR-style head with the same data and budget (for the comparison);
``--out`` writes somewhere else than the committed weights.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch

import detector
from detector import dataset, evaluate
from roomseg_jax.benchmarks import door_eval  # the door operating point is chosen on scan sequences
from detector.fit import fit
from detector.model import ModelConfig, count_parameters

TRAIN_VIEWS_PER_SCENE = 50
VAL_VIEWS_PER_SCENE = 50


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="training seed (init, batch order, augmentation)")
    ap.add_argument("--kind", default="centernet", choices=["centernet", "detr"])
    ap.add_argument("--width", type=int, default=32)
    ap.add_argument("--box-head", default="ltrb", choices=["size", "ltrb"])
    ap.add_argument("--levels", type=int, default=2, choices=[1, 2],
                    help="centernet heat-map levels: 1 = stride 8; 2 = + stride 16 for large boxes")
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=None, help="default 3e-3 (centernet), 5e-4 (detr)")
    ap.add_argument("--train-scenes", type=int, default=len(dataset.SPLIT_SEEDS["train"]))
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (1: deterministic and measured robust to a busy second core)")
    ap.add_argument("--out", type=Path, default=detector.DEFAULT_WEIGHTS)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.use_deterministic_algorithms(True)
    t0 = time.perf_counter()
    log = lambda *a: print(f"[{time.perf_counter() - t0:6.0f}s]", *a, flush=True)  # noqa: E731

    seeds = {k: list(v) for k, v in dataset.SPLIT_SEEDS.items()}
    seeds["train"] = seeds["train"][:args.train_scenes]
    train = dataset.build_split(seeds["train"], TRAIN_VIEWS_PER_SCENE, log=log)
    log(f"data: {len(train)} train views")

    cfg = ModelConfig(kind=args.kind, width=args.width, box_head=args.box_head,
                      levels=args.levels if args.kind == "centernet" else 1)
    lr = args.lr if args.lr is not None else (3e-3 if args.kind == "centernet" else 5e-4)
    model = fit(train.images, train.boxes, train.labels, cfg, epochs=args.epochs, seed=args.seed,
                batch=args.batch, lr=lr, ignore=train.ignore, log=log)
    hw = tuple(train.images.shape[1:3])
    det = detector.DoorDetector(model, cfg, hw)
    detector.save(model, cfg, hw, args.out, 0.5)  # kept if the evaluation below fails
    val = dataset.build_split(seeds["val"], VAL_VIEWS_PER_SCENE, log=log)
    test = evaluate.test_views(log=log)
    log(f"data: {len(val)} val, {len(test)} test views")
    det.flip_test = evaluate.choose_flip_test(det, val)
    val_dets = det.detect(val.images, min_score=0.01)
    det.accept_score = evaluate.choose_accept_score(val_dets, val)
    det.door_score = door_eval.choose_door_score(det, seeds["val"], log=log)
    metrics = {"val": evaluate.view_metrics(det, val), "test": evaluate.view_metrics(det, test)}
    log(f"metrics: {json.dumps(metrics)}")

    detector.save(model, cfg, hw, args.out, det.accept_score)
    detector.write_manifest(args.out, {
        "config": dataclasses.asdict(cfg),
        "parameters": count_parameters(model),
        "accept_score": det.accept_score,
        "door_score": det.door_score,
        "flip_test": det.flip_test,
        "data_seeds": seeds,
        "views_per_scene": {"train": TRAIN_VIEWS_PER_SCENE, "val": VAL_VIEWS_PER_SCENE,
                            "test": evaluate.TEST_VIEWS_PER_SCENE, "ipa_test": evaluate.IPA_VIEWS_PER_MAP},
        "test_sources": sorted(set(test.source.tolist())),
        "training": {"seed": args.seed, "epochs": args.epochs, "batch": args.batch, "lr": lr,
                     "threads": args.threads, "train_views": len(train),
                     "wall_clock_s": round(time.perf_counter() - t0, 1)},
        "metrics": metrics,
        "command": "python -m experiments.train_detector " + " ".join(argv if argv is not None else sys.argv[1:]),
    })
    log(f"wrote {args.out} ({args.out.stat().st_size / 2**20:.2f} MB) and its manifest")
    return 0


if __name__ == "__main__":
    sys.exit(main())
