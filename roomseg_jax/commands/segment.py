"""``roomseg segment``: offline room segmentation of a complete (or explored) ipa-style map.

CONTRACT (docs/ARCHITECTURE.md): ``roomseg segment --method morphological|distance|voronoi --map M.png --out DIR``
(also ``--method passages``: the project's door + passage rule, ``baselines.passages``)
writes ``DIR/labels.npy`` (int32, same shape as M, 0 = no room) and ``DIR/labels.png``. With ``--gt``
the scores against the ground truth (``roomseg_jax.metrics``) are printed and written to
``DIR/metrics.json``.

Inputs are checked first (``commands._validate``, before jax is imported): the map and ground truth
read by the one image reader ``sim.image_io.read_gray`` (the one ``roomseg run`` uses), their sizes
(the same, under the ``--max-pixels`` cap), a free pixel in the map, a room in the ground truth,
``--resolution`` (:data:`RESOLUTION_RANGE`), ``--param`` (a number >= 0: every parameter is a size,
an area or a count; ``lower_m2`` below ``upper_m2``) and a writable ``--out`` that may hold a run
(``roomseg_jax.run_folder``: the files written are listed in its manifest, and a file of that name
that no roomseg command wrote is not overwritten). Each problem is one line, exit code 2. A ground
truth of one room, or a result of no room, is a warning line.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from roomseg_jax import run_folder as RF
from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError

RESOLUTION_RANGE = (0.005, 1.0)   # metres per pixel: building maps are drawn at 0.01-0.1
OUTPUTS = ("labels.npy", "labels.png", "metrics.json")


def add_arguments(p) -> None:
    from roomseg_jax.baselines.offline import SEGMENTER_NAMES
    p.add_argument("--method", required=True, choices=SEGMENTER_NAMES, help="offline segmenter")
    p.add_argument("--map", required=True, type=Path,
                   help="ipa-style PNG map (free >= 250); PATH:robot=1-3[:seed=N]: its robot-built version")
    p.add_argument("--out", required=True, help="output directory")   # a str: '' must not become '.'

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
        if params[name] < 0:
            raise UsageError(f"--param {item!r}: expected a number >= 0 (every segmenter parameter is a size, "
                             "an area or a count)")
    return params


@dataclass
class Checked:
    gray: object      # uint8[H, W] map
    gt: object        # int32[H, W] rooms of --gt, or None
    params: dict
    warnings: list    # printed once every check passed (a refusal stays one line)


def validate(args) -> Checked:
    """Every input checked before the segmenter (and jax) is imported."""
    lo, hi = RESOLUTION_RANGE
    if not (math.isfinite(args.resolution) and lo <= args.resolution <= hi):
        V.fail("--resolution", args.resolution, f"expected metres per pixel in [{lo}, {hi}] (ipa maps: 0.05)")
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
    RF.check_clashes(args.out, OUTPUTS)
    warning = None if gt is None else V.few_rooms("--gt", args.gt, V.room_count(gt, gray >= V.FREE_GRAY))
    return Checked(gray, gt, params, [warning] if warning else [])


def _check_params(method: str, fn, params: dict) -> None:
    """Parameter names against the segmenter's keywords (where it lists them), and its area window
    (``lower_m2`` < ``upper_m2``, defaults filled in)."""
    import inspect
    sig = inspect.signature(fn)
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    names = [n for n, p in sig.parameters.items() if p.kind is p.KEYWORD_ONLY]
    for name in params:
        if name not in names:
            raise UsageError(f"--param {name}: not a parameter of {method}; expected one of {', '.join(names)}")
    window = {n: params.get(n, sig.parameters[n].default) for n in ("lower_m2", "upper_m2") if n in names}
    if len(window) == 2 and not window["lower_m2"] < window["upper_m2"]:
        given = " / ".join(f"--param {n}={params[n]}" for n in window if n in params)
        raise UsageError(f"{given}: expected lower_m2 < upper_m2 (the room area window of {method}), got "
                         f"lower_m2={window['lower_m2']}, upper_m2={window['upper_m2']}")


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
    for line in checked.warnings:
        V.warn("segment", line)
    from roomseg_jax.metrics import segmentation_scores
    RF.write_manifest(args.out, set(OUTPUTS) | RF.owned(args.out))
    npy, png = write_labels(Path(args.out), labels)
    print(f"{args.method}: {int(labels.max())} rooms -> {npy}, {png}")
    if not labels.any():
        V.warn("segment", f"--method {args.method}: no room found on {args.map} (no region fits the segmenter's "
                          f"area window at --resolution {args.resolution} m per pixel)")
    if checked.gt is not None:
        scores = segmentation_scores(labels, checked.gt)
        (Path(args.out) / "metrics.json").write_text(json.dumps(
            dict(method=args.method, map=str(args.map), gt=str(args.gt), params=checked.params, **scores), indent=2))
        print(" ".join(f"{k}={100 * v:.1f}%" if isinstance(v, float) else f"{k}={v}" for k, v in scores.items()))
    return 0
