"""``load_map``: one loader for every map format, on the map's own grid (``grid.GridMap``).

Formats (the spec a command's ``--map`` takes):
* ``PATH.png`` / ``PATH.pgm`` (any other image): ipa-style, free where gray >= 250 (a map_saver PGM's
  254 too), ``resolution`` given or 0.05 m; ``furniture=`` its furnished variant, ``gt=`` its gray
  ipa ground truth (``metrics.ipa_gt_labels``); ``fill`` "rooms".
* ``PATH.yaml`` / ``.yml``: ROS map_server (image, resolution, origin, negate, free_thresh,
  occupied_thresh, mode); free cells by ``sim.image_io.ros_free``; ``gt=`` a colour-per-room image.
* ``rose2:PNG[:gt=GT]``: a ROSE2 map (254 free, 205 unknown, 0 occupied) with its colour ground truth.
* ``PATH.npy``: OccupancyGrid values (-1 unknown, 0..100; ``occupancy.cells``), row 0 at the top.
* ``BAG[:TOPIC[@TIME]]``: a ``nav_msgs/OccupancyGrid`` of a ROS 1 / ROS 2 bag (``rosbag.read_grid``).
Images are read by the one reader of every command (``sim.image_io.read_gray`` / ``read_colour``).
Errors are ValueError / FileNotFoundError whose message starts with the file and says what was expected.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from roomseg_jax.maps import occupancy, rosbag
from roomseg_jax.maps.grid import WORKING_CELL_M, GridMap
from roomseg_jax.sim import image_io

IPA_FREE_GRAY = 250   # ipa maps (and map_saver's 254): free space >= 250


def _exists(path) -> Path:
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file")
    return p


def _checked_size(path: Path, max_cells: int | None) -> None:
    size = image_io.image_size(path)
    if max_cells is not None and size is not None and size[0] * size[1] > max_cells:
        raise ValueError(f"{path}: {size[1]} x {size[0]} = {size[0] * size[1]:,} px, over the cap of {max_cells:,}")


def _colour_gt(gt, ref_shape, ref_name: str) -> np.ndarray:
    """int32 rooms of a colour-per-room image (``sim.maps_io``'s rule for ROS and ROSE2 maps)."""
    from roomseg_jax.sim.maps_io import _colour_rooms   # the rule run / render use (imports jax)
    return _colour_rooms(gt, np.zeros(ref_shape, np.uint8), ref_name)


def _image(path, resolution, gt, furniture, max_cells) -> GridMap:
    from roomseg_jax.metrics import ipa_gt_labels
    p = _exists(path)
    _checked_size(p, max_cells)
    gray = image_io.read_gray(p, "map")
    free = gray >= IPA_FREE_GRAY
    if not free.any():
        raise ValueError(f"{p}: no free pixel (free space must be gray >= {IPA_FREE_GRAY}; the image's brightest "
                         f"is {int(gray.max())})")
    extras = {}
    for name, f in (("furniture", furniture), ("gt", gt)):
        if f is None:
            continue
        other = image_io.read_gray(_exists(f), "furnished map" if name == "furniture" else "ground truth")
        if other.shape != gray.shape:
            raise ValueError(f"{f}: {other.shape[1]} x {other.shape[0]} px but the map {p} is "
                             f"{gray.shape[1]} x {gray.shape[0]} px: they must be the same size")
        extras[name] = free & (other < IPA_FREE_GRAY) if name == "furniture" else ipa_gt_labels(other)
    return GridMap(free, resolution or WORKING_CELL_M, (0.0, 0.0), occupied=~free, fill="rooms",
                   source=str(path), kind="ipa", **extras)


def _field(path, meta: dict, key: str, default, lo: float, hi: float) -> float:
    v = meta.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{path}: field {key}={v!r}: expected a number in [{lo}, {hi}]")
    return float(v)


def _ros_yaml(path, gt, max_cells) -> GridMap:
    import yaml
    p = _exists(path)
    try:
        meta = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{p}: not valid YAML ({' '.join(str(e).split())})") from None
    if not isinstance(meta, dict) or "image" not in meta or "resolution" not in meta:
        raise ValueError(f"{p}: expected a ROS map_server YAML (a mapping with image, resolution, origin)")
    res = _field(p, meta, "resolution", None, 1e-6, 1e3)
    if str(meta.get("mode", "trinary")) not in image_io.ROS_MODES:
        raise ValueError(f"{p}: field mode={meta['mode']!r}: expected one of {', '.join(image_io.ROS_MODES)}")
    free_t = _field(p, meta, "free_thresh", image_io.ROS_FREE_THRESH, 0.0, 1.0)
    occ_t = _field(p, meta, "occupied_thresh", occupancy.ROS_OCCUPIED_THRESH, 0.0, 1.0)
    origin = meta.get("origin", [0.0, 0.0, 0.0])
    if not (isinstance(origin, (list, tuple)) and 2 <= len(origin) <= 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin)):
        raise ValueError(f"{p}: field origin={origin!r}: expected [x, y, yaw] (numbers)")
    img_path = _exists(p.parent / str(meta["image"]))
    _checked_size(img_path, max_cells)
    img = image_io.read_gray(img_path, f"{p} image")
    free = image_io.ros_free(img, meta)
    if str(meta.get("mode", "trinary")) == "raw":
        occupied = img.astype(np.float64) > 100.0 * occ_t
    else:
        prob = img / 255.0 if int(meta.get("negate", 0)) else (255.0 - img) / 255.0
        occupied = prob > occ_t
    if not free.any():
        raise ValueError(f"{p}: no free cell in its image {img_path} (occupancy below free_thresh={free_t})")
    rooms = None if gt is None else _colour_gt(_exists(gt), img.shape, str(p))
    return GridMap(free, res, (float(origin[0]), float(origin[1])), occupied=occupied, gt=rooms,
                   source=str(path), kind="ros")


def _rose2(spec: str, resolution, max_cells) -> GridMap:
    path, *opts = spec[len("rose2:"):].split(":gt=")
    p = _exists(path)
    _checked_size(p, max_cells)
    img = image_io.read_gray(p, "map")
    rooms = _colour_gt(_exists(opts[0]), img.shape, str(p)) if opts else None
    return GridMap(img >= IPA_FREE_GRAY, resolution or WORKING_CELL_M, occupied=img < 128, gt=rooms,
                   source=spec, kind="rose2")


def _values(values, resolution, origin, gt, source: str, kind: str) -> GridMap:
    free, occupied = occupancy.cells(values, what=source)
    rooms = None if gt is None else _colour_gt(_exists(gt), free.shape, source)
    return GridMap(free, resolution, origin, occupied=occupied, gt=rooms, source=source, kind=kind)


def load_map(spec, *, resolution: float | None = None, origin=None, gt=None, furniture=None,
             max_cells: int | None = None) -> GridMap:
    """The map of ``spec`` (a path or spec string, see the module docstring) on its own grid.

    ``resolution`` (m / cell) and ``origin`` ((x, y) m) apply to the formats that carry none (images,
    ROSE2, ``.npy``; default 0.05 m and (0, 0)); ``gt`` a ground-truth image, ``furniture`` an ipa
    furnished map; ``max_cells`` refuses a larger map before it is decoded."""
    spec = str(spec)
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"{spec}: resolution must be a positive number of metres per cell, got {resolution}")
    path, topic, when = rosbag.split_spec(spec)
    suffix = Path(spec).suffix.lower()
    if furniture is not None and (spec.startswith("rose2:") or rosbag.is_bag(path)
                                  or suffix in (".yaml", ".yml", ".npy")):
        raise ValueError(f"{spec}: a furnished variant applies to ipa image maps only")
    if spec.startswith("rose2:"):
        grid = _rose2(spec, resolution, max_cells)
        return grid if origin is None else dataclasses.replace(grid, origin_xy=tuple(origin))
    if rosbag.is_bag(path):
        g = rosbag.read_grid(path, topic, when, max_cells)
        return _values(g.values, g.resolution, g.origin_xy, gt, spec, "bag")
    if suffix in (".yaml", ".yml"):
        return _ros_yaml(spec, gt, max_cells)
    if suffix == ".npy":
        try:
            values = np.load(_exists(spec), allow_pickle=False)
        except ValueError as e:
            raise ValueError(f"{spec}: not a readable .npy array ({e})") from None
        if max_cells is not None and values.size > max_cells:
            raise ValueError(f"{spec}: {values.size:,} cells, over the cap of {max_cells:,}")
        return _values(values, resolution or WORKING_CELL_M, origin or (0.0, 0.0), gt, spec, "occupancy")
    grid = _image(spec, resolution, gt, furniture, max_cells)
    return grid if origin is None else dataclasses.replace(grid, origin_xy=tuple(origin))


__all__ = ["load_map", "IPA_FREE_GRAY"]
