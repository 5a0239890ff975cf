"""``roomseg detector-eval``: door detector AP on unseen views and the door-extraction table.

Prints (and with ``--json`` writes) the figures of issue #4: AP50 of open doors on the test views
(procedural test seeds + scenes extruded from the real maps when present), the fraction of
hard-negative views with a false open-door detection, and precision / recall of doors after a
full scan sequence for rays only, vision only and fused.

Inputs are checked before torch is imported (``commands._validate``): the weights file (``--weights``,
else ``$ROOMSEG_DETECTOR_WEIGHTS``, else the shipped one) exists and matches the sha256 of the
manifest beside it, ``--door-scenes`` is at least 1, something is left to evaluate, and ``--json``
can be written. Each problem is one line, exit code 2.
"""

from __future__ import annotations

import json
from pathlib import Path

from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError


def add_arguments(p) -> None:
    p.add_argument("--weights", type=Path, default=None, help="detector weights (default: the committed ones)")
    p.add_argument("--door-scenes", type=int, default=12, help="test scenes of the scan-sequence table")
    p.add_argument("--skip-views", action="store_true", help="skip the view metrics (AP, hard negatives)")
    p.add_argument("--skip-doors", action="store_true", help="skip the door-extraction table")
    p.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")


def validate(args) -> Path:
    """The verified weights path; the other options checked."""
    V.int_in("--door-scenes", args.door_scenes, 1, None, "test scenes")
    if args.skip_views and args.skip_doors:
        raise UsageError("--skip-views with --skip-doors: nothing left to evaluate (drop one of them)")
    if args.json is not None:
        V.out_file("--json", args.json)
    return V.detector_weights(args.weights)


def main(args) -> int:
    try:
        weights = getattr(args, "_checked", None) or validate(args)
    except UsageError as e:
        return V.report("detector-eval", e)
    import torch

    import detector
    import detector.evaluate as evaluate
    from roomseg_jax.benchmarks import door_eval
    from detector.dataset import SPLIT_SEEDS

    torch.set_num_threads(2)
    try:
        det = detector.load(weights)
    except detector.WeightsError as e:     # verified above; torch may still refuse a damaged file
        return V.report("detector-eval", f"--weights {weights}: {e}")
    out = {"weights": str(weights), "accept_score": det.accept_score,
           "door_score": det.door_score}
    if not args.skip_views:
        views = evaluate.test_views()
        m = evaluate.view_metrics(det, views)
        m["sources"] = sorted(set(views.source.tolist()))
        out["views"] = m
        print(f"test views: {m['views']} ({', '.join(m['sources'])}); open boxes {m['open_boxes']}, "
              f"hard-negative views {m['hard_negative_views']}")
        print(f"AP50 open doors   {m['ap50_open']:.3f}   (target >= 0.90)")
        print(f"AP50 closed doors {m['ap50_closed']:.3f}")
        print(f"open doors at score >= {m['accept_score']}: precision {m['open_precision']:.3f}, "
              f"recall {m['open_recall']:.3f}")
        print(f"hard-negative views with a false open door: {m['hard_negative_false_open_rate']:.3f} "
              f"(target <= 0.05)")
    if not args.skip_doors:
        table = door_eval.door_table(det, SPLIT_SEEDS["test"][:args.door_scenes])
        out["doors"] = table
        print(f"\ndoors after a full scan sequence, {len(table['scenes'])} unseen scenes, "
              f"end points within {table['tol_m']} m (boxes from score {det.door_score or det.accept_score}):")
        print(door_eval.format_table(table))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0
