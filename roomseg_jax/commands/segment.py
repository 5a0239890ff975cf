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
``--resolution`` (:data:`RESOLUTION_RANGE`), ``--param`` (a number >= 0: every parameter is a size,
an area or a count; ``lower_m2`` below ``upper_m2``) and a writable ``--out`` that may hold a run
(``roomseg_jax.run_folder``: the files written are listed in its manifest, and a file of that name
that no roomseg command wrote is not overwritten). Each problem is one line, exit code 2. A ground
truth of one room, or a result of no room, is a warning line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roomseg_jax import run_folder as RF
from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError

from roomseg_jax.export.writer import RESULT_FILES as OUTPUTS   # the files the one writer makes

RESOLUTION_RANGE = (0.005, 1.0)   # metres per pixel: building maps are drawn at 0.01-0.1


def add_arguments(p) -> None:
    from roomseg_jax.baselines.offline import SEGMENTER_NAMES
    p.add_argument("--method", required=True, choices=SEGMENTER_NAMES, help="offline segmenter")
    p.add_argument("--map", required=True, type=Path,
                   help="ipa PNG / PGM (free >= 250), map_server YAML, rose2:PNG[:gt=GT], .npy, BAG[:TOPIC[@TIME]]; "
                        "...:robot=1-3[:seed=N]: its robot-built version")
    p.add_argument("--out", required=True, help="output directory")   # a str: '' must not become '.'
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
        if params[name] < 0:
            raise UsageError(f"--param {item!r}: expected a number >= 0 (every segmenter parameter is a size, "
                             "an area or a count)")
    return params


@dataclass
class Checked:
    map: object       # maps.GridMap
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
    if args.gt is not None:
        V.input_file("--gt", args.gt)
    spec, mods = V.split_map_modifiers("--map", str(args.map))
    if mods["frames"] != "gt":
        V.fail("--map", args.map, "frames= chooses the world of roomseg run; segment reads the map only")
    from roomseg_jax.maps import load_map   # every map format, one loader (issue 42)
    try:
        grid = load_map(spec, resolution=args.resolution, gt=args.gt, max_cells=cap)
    except (ValueError, OSError) as e:
        raise UsageError(f"--map {V.one_line(e)}") from None
    grid = V.robot_grid(grid, mods)
    if grid.gt is not None and not (grid.gt[grid.free] > 0).any():
        V.fail("--gt", args.gt, "holds no room on the map's free space (ipa: white rooms, gray > 250, of more "
                                "than 100 px each; ROS / ROSE2: one colour per room)")
    V.out_dir("--out", args.out)
    RF.check_clashes(args.out, OUTPUTS)
    n_rooms = None if grid.gt is None else len(np.unique(grid.gt[grid.free & (grid.gt > 0)]))
    warning = None if n_rooms is None else V.few_rooms("--gt", args.gt, n_rooms)
    return Checked(grid, grid.gt, params, [warning] if warning else [])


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
        from roomseg_jax.api import segment as segment_map   # at any resolution, via the 5 cm grid
        try:
            seg = segment_map(checked.map, args.method, **checked.params)
        except (ValueError, TypeError) as err:     # a parameter value or resolution the segmenter refuses
            if not checked.params and args.resolution == 0.05:
                raise                                 # nothing the user chose: an internal error
            raise UsageError(f"--method {args.method}: {V.one_line(err)}") from err
    except UsageError as err:
        return V.report("segment", err)
    for line in checked.warnings:
        V.warn("segment", line)
    RF.write_manifest(args.out, set(OUTPUTS) | RF.owned(args.out))
    files = seg.write(args.out)   # the files of a run's episode (export.writer)
    print(f"{args.method}: {len(seg.rooms)} rooms -> {args.out}/ ({', '.join(files)})")
    if not seg.rooms:
        V.warn("segment", f"--method {args.method}: no room found on {args.map} (no region fits the segmenter's "
                          f"area window at --resolution {args.resolution} m per pixel)")
    if checked.gt is not None:   # the scores api.segment put into metrics.json
        keys = ("precision", "recall", "precision_area", "recall_area", "iou", "n_segments", "n_rooms")
        print(" ".join(f"{k}={100 * seg.metrics[k]:.1f}%" if isinstance(seg.metrics[k], float) else
                       f"{k}={seg.metrics[k]}" for k in keys if k in seg.metrics))
    return 0
