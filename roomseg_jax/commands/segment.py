"""``roomseg segment``: offline room segmentation of a complete (or explored) ipa-style map.

CONTRACT (docs/ARCHITECTURE.md): ``roomseg segment --method morphological|distance|voronoi --map M.png --out DIR``
(also ``--method passages``: the project's door + passage rule, ``baselines.passages``)
writes ``DIR/labels.npy`` (int32, same shape as M, 0 = no room) and ``DIR/labels.png``. ``--map``
takes every format of ``maps.load_map`` at any resolution (segmented on the 5 cm grid, labels back on
the map's); the files are those of a run's episode (``export.writer``: labels PNG + map_server YAML,
rooms.json, topology.json, rooms.geojson, overlay, metrics.json). With ``--gt`` the scores against the
ground truth (``roomseg_jax.metrics``) are printed and written to ``DIR/metrics.json``.

Inputs are checked first (``commands._validate``, before jax is imported): the map and ground truth
read by the one image reader ``sim.image_io.read_gray`` (the one ``roomseg run`` uses), their sizes
(the same, under the ``--max-pixels`` cap), a free pixel in the map, a room in the ground truth,
``--resolution``, ``--param`` and a writable ``--out``. Each problem is one line, exit code 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError


def add_arguments(p) -> None:
    from roomseg_jax.baselines.offline import SEGMENTER_NAMES
    p.add_argument("--method", required=True, choices=SEGMENTER_NAMES, help="offline segmenter")
    p.add_argument("--map", required=True, type=Path,
                   help="ipa PNG / PGM (free >= 250), map_server YAML, rose2:PNG[:gt=GT], .npy, BAG[:TOPIC[@TIME]]")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--gt", type=Path, help="ground truth (ipa *_gt_segmentation.png for an image map, one colour "
                                           "per room for the others): print and write scores")
    p.add_argument("--resolution", type=float, default=0.05,
                   help="metres per pixel of an image or .npy map (default 0.05; YAML and bags carry their own)")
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
    map: object       # maps.GridMap
    gt: object        # int32[H, W] rooms of --gt, or None
    params: dict


def validate(args) -> Checked:
    """Every input checked before the segmenter (and jax) is imported."""
    if not (math.isfinite(args.resolution) and args.resolution > 0):
        V.fail("--resolution", args.resolution, "expected a positive number (metres per pixel)")
    params = _parse_params(args.param)
    cap = V.max_pixels(args.max_pixels)
    if args.gt is not None:
        V.input_file("--gt", args.gt)
    from roomseg_jax.maps import load_map   # every map format, one loader (issue 42)
    try:
        grid = load_map(str(args.map), resolution=args.resolution, gt=args.gt, max_cells=cap)
    except (ValueError, OSError) as e:
        raise UsageError(f"--map {V.one_line(e)}") from None
    if grid.gt is not None and not (grid.gt[grid.free] > 0).any():
        V.fail("--gt", args.gt, "holds no room on the map's free space (ipa: white rooms, gray > 250, of more "
                                "than 100 px each; ROS / ROSE2: one colour per room)")
    V.out_dir("--out", args.out)
    return Checked(grid, grid.gt, params)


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
        from roomseg_jax.api import segment as segment_map   # at any resolution, via the 5 cm grid
        try:
            seg = segment_map(checked.map, args.method, **checked.params)
        except (ValueError, TypeError) as err:     # a parameter value or resolution the segmenter refuses
            if not checked.params and args.resolution == 0.05:
                raise                                 # nothing the user chose: an internal error
            raise UsageError(f"--method {args.method}: {V.one_line(err)}") from err
    except UsageError as err:
        return V.report("segment", err)
    files = seg.write(args.out)   # the files of a run's episode (export.writer)
    print(f"{args.method}: {len(seg.rooms)} rooms -> {args.out}/ ({', '.join(files)})")
    if checked.gt is not None:   # the scores api.segment put into metrics.json
        keys = ("precision", "recall", "precision_area", "recall_area", "iou", "n_segments", "n_rooms")
        print(" ".join(f"{k}={100 * seg.metrics[k]:.1f}%" if isinstance(seg.metrics[k], float) else
                       f"{k}={seg.metrics[k]}" for k in keys if k in seg.metrics))
    return 0
