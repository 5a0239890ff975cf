"""``roomseg segment``: offline room segmentation of a complete (or explored) ipa-style map.

CONTRACT (docs/ARCHITECTURE.md): ``roomseg segment --method morphological|distance|voronoi --map M.png --out DIR``
(also ``--method passages``: the project's door + passage rule, ``baselines.passages``)
writes ``DIR/labels.npy`` (int32, same shape as M, 0 = no room) and ``DIR/labels.png``. With ``--gt``
the scores against the ground truth (``roomseg_jax.metrics``) are printed and written to
``DIR/metrics.json``.

Inputs are checked first (``commands._validate``, before jax is imported): the map and ground truth
read by the one image reader ``sim.image_io.read_gray`` (the one ``roomseg run`` uses), their sizes
(the same, under the ``--max-pixels`` cap), a free pixel in the map, a room in the ground truth,
``--resolution``, ``--param`` and a writable ``--out``. Each problem is one line, exit code 2.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError


def add_arguments(p) -> None:
    from roomseg_jax.baselines.offline import SEGMENTER_NAMES
    p.add_argument("--method", required=True, choices=SEGMENTER_NAMES, help="offline segmenter")
    p.add_argument("--map", required=True, type=Path,
                   help="ipa-style PNG map (free >= 250); PATH:robot=1-3[:seed=N]: its robot-built version")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--gt", type=Path, help="ipa ground truth *_gt_segmentation.png: print and write scores")
    p.add_argument("--resolution", type=float, default=0.05, help="metres per pixel (default 0.05)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a segmenter parameter, e.g. --param upper_m2=60 (repeatable)")
    p.add_argument("--max-pixels", type=int, default=None,
                   help=f"refuse maps larger than this many pixels (default {V.DEFAULT_MAX_PIXELS:,}, "
                        f"or ${V.MAX_PIXELS_ENV})")


def _parse_params(items: list[str]) -> dict:
    params = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--param {item!r}: expected NAME=VALUE")
        try:
            params[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            raise UsageError(f"--param {item!r}: expected a number, got {value!r}") from None
        if not math.isfinite(params[name]):
            raise UsageError(f"--param {item!r}: expected a finite number")
    return params


@dataclass
class Checked:
    gray: object      # uint8[H, W] map
    gt: object        # int32[H, W] rooms of --gt, or None
    params: dict


def validate(args) -> Checked:
    """Every input checked before the segmenter (and jax) is imported."""
    if not (math.isfinite(args.resolution) and args.resolution > 0):
        V.fail("--resolution", args.resolution, "expected a positive number (metres per pixel)")
    params = _parse_params(args.param)
    cap = V.max_pixels(args.max_pixels)
    mods = V.map_modifiers("--map", str(args.map))
    if mods["frames"] != "gt":
        V.fail("--map", args.map, "frames= chooses the world of roomseg run; segment reads the map only")
    path = mods["path"]
    gray = V.image("--map", path, cap)
    V.has_free("--map", path, gray)
    gt = None
    if args.gt is not None:
        gt_gray = V.image("--gt", args.gt, cap)
        V.same_size("--gt", args.gt, gt_gray, "--map", path, gray)
        gt = V.ipa_rooms("--gt", args.gt, gt_gray, gray >= V.FREE_GRAY, path)
    gray, gt = V.robot_input(gray, gt, mods)
    V.out_dir("--out", args.out)
    return Checked(gray, gt, params)


def _check_params(method: str, fn, params: dict) -> None:
    """Parameter names against the segmenter's keywords (where it lists them)."""
    import inspect
    sig = inspect.signature(fn)
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    names = [n for n, p in sig.parameters.items() if p.kind is p.KEYWORD_ONLY]
    for name in params:
        if name not in names:
            raise UsageError(f"--param {name}: not a parameter of {method}; expected one of {', '.join(names)}")


def main(args) -> int:
    try:
        checked = getattr(args, "_checked", None) or validate(args)
        from roomseg_jax.baselines.offline import get_segmenter
        segment = get_segmenter(args.method)
        _check_params(args.method, segment, checked.params)
        from roomseg_jax.baselines._maps import free_mask, write_labels
        try:
            labels = segment(free_mask(checked.gray), args.resolution, **checked.params)
        except (ValueError, TypeError) as err:     # a parameter value or resolution the segmenter refuses
            if not checked.params and args.resolution == 0.05:
                raise                                 # nothing the user chose: an internal error
            raise UsageError(f"--method {args.method}: {V.one_line(err)}") from err
    except UsageError as err:
        return V.report("segment", err)
    from roomseg_jax.metrics import segmentation_scores
    npy, png = write_labels(args.out, labels)
    print(f"{args.method}: {int(labels.max())} rooms -> {npy}, {png}")
    if checked.gt is not None:
        scores = segmentation_scores(labels, checked.gt)
        (Path(args.out) / "metrics.json").write_text(json.dumps(
            dict(method=args.method, map=str(args.map), gt=str(args.gt), params=checked.params, **scores), indent=2))
        print(" ".join(f"{k}={100 * v:.1f}%" if isinstance(v, float) else f"{k}={v}" for k, v in scores.items()))
    return 0
