"""Input checks of every command, run before jax or torch is imported (issue 18).

Why here: a rejection should take about a second and come before any work, not 5-9 s of imports
or minutes of computing. This module imports only the standard library at module level; numpy,
cv2, yaml and scipy load when a check needs them, never jax or torch. A failed check raises
:class:`UsageError`, one line ``<option> <value>: <what was expected>``; :func:`report` prints it as
``roomseg <cmd>: error: ...`` and gives exit code 2.

Limits: a map of more than :data:`DEFAULT_MAX_PIXELS` pixels (or cells after a YAML map's resampling)
is refused from its header, before it is decoded (``--max-pixels N`` or ``ROOMSEG_MAX_PIXELS=N``
raise the cap; the largest real ipa map, office_g, is 4.7 M px); ``--starts`` is at most
:data:`MAX_STARTS`.

Run folders (``--out``: where a run may go, its fingerprint and manifest, ``--fresh``, damaged
episodes) follow ``roomseg_jax.run_folder``; :func:`run_parts` and :func:`config_parts` make the
fingerprint's parts.

YAML input (``--config``, a map_server YAML) is bounded before it is built (:func:`yaml_file`: size,
nesting, aliases), and every error line is at most :data:`MAX_LINE` characters (:func:`one_line`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from roomseg_jax.checksums import sha256_file
from roomseg_jax.host_devices import cpu_device_count
from roomseg_jax.run_folder import check_creatable
from roomseg_jax.run_folder import out_dir as out_dir   # re-exported: the commands check --out with it
# sim.spec is standard library only; its seed range and kinds are re-exported (V.MAX_SEED checks every --seed)
from roomseg_jax.sim.spec import MAX_SEED as MAX_SEED
from roomseg_jax.sim.spec import PROCEDURAL_KINDS as PROCEDURAL_KINDS
from roomseg_jax.sim.grid import CELL_M
from roomseg_jax.sim.spec import parse_map_modifiers, parse_procedural
from roomseg_jax.usage import MAX_LINE as MAX_LINE
from roomseg_jax.usage import UsageError as UsageError
from roomseg_jax.usage import fail as fail
from roomseg_jax.usage import one_line as one_line

MAX_PIXELS_ENV = "ROOMSEG_MAX_PIXELS"
DEFAULT_MAX_PIXELS = 8_000_000       # ~2,800 px a side; 8000 x 8000 (64 M px) ran out of memory in 3 min
MAX_STARTS = 10_000
FREE_GRAY = 250                      # ipa maps: free space is gray >= 250 (baselines._maps.FREE_MIN_GRAY)
WEIGHTS_ENV = "ROOMSEG_DETECTOR_WEIGHTS"    # detector.WEIGHTS_ENV
YAML_MAX_BYTES = 1 << 20             # a config or map_server YAML is a few hundred bytes
YAML_MAX_DEPTH = 32                  # nesting levels (the configuration tree has two)
YAML_MAX_NODES = 100_000             # nodes after aliases are expanded (an alias bomb: billions)
RENDER_EXTS = (".png", ".jpg", ".jpeg", ".pdf", ".svg", ".tif", ".tiff", ".webp")




def report(command: str, err) -> int:
    """Prints ``roomseg <command>: error: <err>`` on one line of stderr; returns the exit code 2."""
    print(f"roomseg {command}: error: {one_line(err)}", file=sys.stderr)
    return 2


def warn(command: str, text) -> None:
    """``roomseg <command>: warning: <text>`` on one line of stderr: an input that works but may not
    mean what the user thinks (a ground truth of one room)."""
    print(f"roomseg {command}: warning: {one_line(text)}", file=sys.stderr)


# ----------------------------------------------------------------------------- numbers
def int_in(option: str, value, lo: int, hi: int | None = None, what: str = "") -> int:
    """``value`` when lo <= value <= hi; else a UsageError naming the range (and ``what`` it counts)."""
    if value is None or (lo <= value and (hi is None or value <= hi)):
        return value
    span = f"at least {lo}" if hi is None else f"{lo}..{hi}"
    fail(option, value, f"expected {span}{' ' + what if what else ''}")


def max_pixels(arg: int | None) -> int:
    """The map size cap: ``--max-pixels``, else ``$ROOMSEG_MAX_PIXELS``, else the default."""
    if arg is not None:
        return int_in("--max-pixels", arg, 1)
    raw = os.environ.get(MAX_PIXELS_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_PIXELS
    if not raw.isdigit() or int(raw) < 1:
        fail(MAX_PIXELS_ENV, repr(raw), "expected a positive integer (pixels)")
    return int(raw)


def _cap(option: str, path, h: int, w: int, cap: int, unit: str = "px") -> None:
    if h * w > cap:
        fail(option, path, f"{w}x{h} {unit} = {h * w:,} {unit}, over the cap of {cap:,} "
                           f"(raise it with --max-pixels N or {MAX_PIXELS_ENV}=N)")


# ----------------------------------------------------------------------------- files and images
def input_file(option: str, path, expected: str = "an image file") -> Path:
    """An existing, readable regular file."""
    p = Path(path)
    if p.is_dir():
        fail(option, p, f"is a folder, expected {expected}")
    if not p.exists():
        fail(option, p, "no such file")
    if not p.is_file():
        fail(option, p, f"is not a regular file, expected {expected}")
    if not os.access(p, os.R_OK):
        fail(option, p, "is not readable (permission denied)")
    return p


def image(option: str, path, cap: int | None = None, expected: str = "an image file"):
    """uint8[H, W] gray image through the one reader (``sim.image_io.read_gray``), its size checked
    against ``cap`` from the header before decoding."""
    p = input_file(option, path, expected)
    from roomseg_jax.sim.image_io import image_size, read_gray
    size = image_size(p)
    if cap is not None and size is not None:
        _cap(option, p, *size, cap)
    try:
        img = read_gray(p, option)
    except (OSError, ValueError) as e:
        raise UsageError(one_line(e)) from None
    if img.size == 0:
        fail(option, p, "an empty image (0 pixels)")
    if cap is not None:
        _cap(option, p, *img.shape, cap)
    return img


def same_size(option: str, path, img, map_option: str, map_path, ref) -> None:
    if img.shape[:2] != ref.shape[:2]:
        fail(option, path, f"is {img.shape[1]}x{img.shape[0]} px but the map {map_path} ({map_option}) is "
                           f"{ref.shape[1]}x{ref.shape[0]} px: they must be the same size")


def has_free(option: str, path, gray) -> None:
    if not (gray >= FREE_GRAY).any():
        fail(option, path, f"no free pixel (free space must be gray >= {FREE_GRAY}; the image's brightest "
                           f"is {int(gray.max())})")


def furniture_leaves_floor(option: str, path, furn, plain) -> None:
    """A furnished map must leave free floor: a cell free in both maps (else no robot can stand)."""
    if not ((plain >= FREE_GRAY) & (furn >= FREE_GRAY)).any():
        fail(option, path, f"covers every free pixel of the map: no floor is left for the robot (a pixel free "
                           f"in both maps, gray >= {FREE_GRAY}, is needed)")


def room_count(rooms, free=None) -> int:
    """How many rooms of ``rooms`` int32[H, W] lie on ``free`` (everywhere when None)."""
    import numpy as np
    on = rooms > 0 if free is None else (rooms > 0) & free
    return int(np.unique(rooms[on]).size)


def few_rooms(option: str, path, n: int) -> str | None:
    """The warning for a ground truth of fewer than two rooms (its scores say little), else None."""
    if n >= 2:
        return None
    return (f"{option} {path}: the ground truth holds {n} room on the map's free space, so precision / recall "
            "only say whether the robot kept it in one piece (expected rooms separated by dark lines)")


def ipa_rooms(option: str, path, gt_gray, free=None, map_path=None):
    """int32[H, W] rooms of an ipa ground truth (``metrics.ipa_gt_labels``); refused when it holds
    none, or none on the map's free space (the scores would be 0 % and the scene has no room)."""
    from roomseg_jax.metrics import ipa_gt_labels
    rooms = ipa_gt_labels(gt_gray)
    if not rooms.any():
        fail(option, path, "holds no room (expected white rooms, gray > 250, of more than 100 px each, "
                           "separated by dark lines)")
    if free is not None and not (free & (rooms > 0)).any():
        fail(option, path, f"no room of the ground truth lies on the free space of the map {map_path}")
    return rooms


def yaml_file(option: str, path):
    """The parsed YAML of a file; a syntax error is one line naming the line and the problem."""
    import yaml
    p = input_file(option, path, "a YAML file")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        fail(option, p, f"not readable as text ({type(e).__name__})")
    try:
        _yaml_bounds(option, p, text)
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "syntax"
        problem = getattr(e, "problem", None) or type(e).__name__
        fail(option, p, f"not valid YAML ({where}: {one_line(problem)})")


def _yaml_bounds(option: str, path, text: str) -> None:
    """Refuses a YAML text over :data:`YAML_MAX_BYTES`, nested deeper than :data:`YAML_MAX_DEPTH` or
    expanding (aliases followed) to more than :data:`YAML_MAX_NODES` nodes, before it is built:
    the event stream is read without recursion, so a deep nesting cannot exhaust the stack."""
    import yaml
    if len(text.encode()) > YAML_MAX_BYTES:
        fail(option, path, f"{len(text.encode()):,} bytes, over the limit of {YAML_MAX_BYTES:,} for a YAML file")
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > YAML_MAX_DEPTH:
                mark = event.start_mark
                fail(option, path, f"nested deeper than {YAML_MAX_DEPTH} levels (line {mark.line + 1}, "
                                   f"column {mark.column + 1})")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
    sizes: dict[int, int] = {}

    def size(node) -> int:        # depth <= YAML_MAX_DEPTH: the recursion is bounded
        key = id(node)
        if key in sizes:
            if sizes[key] < 0:
                fail(option, path, "holds a recursive alias (an anchor used inside itself)")
            return sizes[key]
        sizes[key] = -1
        children = node.value if isinstance(node, yaml.SequenceNode) else (
            [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode) else [])
        sizes[key] = min(1 + sum(size(c) for c in children), YAML_MAX_NODES + 1)
        return sizes[key]

    for doc in yaml.compose_all(text, Loader=yaml.SafeLoader):
        if doc is not None and size(doc) > YAML_MAX_NODES:
            fail(option, path, f"expands to more than {YAML_MAX_NODES:,} values once its aliases are "
                               "followed (an alias bomb?)")


def _number(option, path, meta, key, default=None, lo=None, hi=None, positive=False):
    v = meta.get(key, default)
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok and positive:
        ok = v > 0
    if ok and lo is not None:
        ok = lo <= v <= hi
    if not ok:
        want = "a positive number" if positive else (f"a number in [{lo}, {hi}]" if lo is not None else "a number")
        fail(option, path, f"field {key}={v!r}: expected {want}")
    return float(v)


@dataclass
class MapInput:
    """A checked ``--map`` (plus ``--furniture`` / ``--gt``): what it is and the files it reads."""

    spec: str
    kind: str                                     # "procedural" | "yaml" | "ipa" | "rose2" | "grid"
    files: dict = field(default_factory=dict)     # role -> Path (hashed into the fingerprint)
    procedural: dict | None = None                # kind, seed, clutter
    gray: object = None                           # uint8[H, W] of an ipa / rose2 map
    gt_rooms: object = None                       # int32[H, W] rooms of an ipa --gt
    shape: tuple | None = None                    # (H, W) cells of the scene, where known
    n_gt_rooms: int | None = None                 # rooms of --gt on the map's free space
    modifiers: dict | None = None                 # robot / seed / frames of ``PATH:robot=L...``, when given
    grid: object = None                           # the loaded ``maps.GridMap`` of a "grid" map (rose2, bag, .npy)
    content: str | None = None                    # sha256 of that map's cells, frame and ground truth

    def warnings(self) -> list[str]:
        """What works but may mislead: a ground truth of fewer than two rooms."""
        w = few_rooms("--gt", self.files.get("gt"), self.n_gt_rooms) if self.n_gt_rooms is not None else None
        return [w] if w else []


def map_modifiers(option: str, spec: str) -> dict:
    """``PATH[:robot=L][:seed=N][:frames=gt|geometry]`` -> {path, robot, seed, frames}
    (``sim.spec.parse_map_modifiers``, the loader's parser)."""
    try:
        return parse_map_modifiers(spec)
    except ValueError as e:
        raise UsageError(f"{option} {spec}: {e}") from None


def split_map_modifiers(option: str, spec: str) -> tuple[str, dict]:
    """``SPEC[:robot=L][:seed=N][:frames=...]`` of any map format -> (SPEC, the modifiers): only the
    trailing fields named robot / seed / frames are modifiers (a bag's ``:TOPIC@TIME`` or a ROSE2
    ``:gt=GT`` stay part of SPEC)."""
    fields = spec.split(":")
    k = len(fields)
    while k > 1 and fields[k - 1].partition("=")[0] in ("robot", "seed", "frames"):
        k -= 1
    mods = map_modifiers(option, ":".join(["map", *fields[k:]]))
    mods.pop("path")
    return ":".join(fields[:k]), mods


def _changed(mods: dict) -> dict | None:
    """The modifiers that differ from the clean map's (the fingerprint's ``modifiers``), or None."""
    return {k: v for k, v in mods.items() if v != {"robot": 0, "seed": 0, "frames": "gt"}[k]} or None


def robot_grid(grid, mods: dict):
    """A loaded ``maps.GridMap`` -> its robot-built version (``sim.robot_map``; level 0: unchanged)."""
    if not mods["robot"]:
        return grid
    import dataclasses
    from roomseg_jax.sim.robot_map import degrade
    rm = degrade(grid.free, mods["robot"], mods["seed"], gt=grid.gt)
    return dataclasses.replace(grid, free=rm.plain >= FREE_GRAY, occupied=rm.plain == 0, furniture=None,
                               gt=rm.gt)


def robot_input(gray, rooms, mods: dict):
    """(gray, rooms) of the clean map -> those of its robot-built version (``sim.robot_map``),
    the map the loader builds from the same modifiers (level 0: unchanged)."""
    if not mods["robot"]:
        return gray, rooms
    from roomseg_jax.sim.robot_map import degrade
    rm = degrade(gray >= FREE_GRAY, mods["robot"], mods["seed"], gt=rooms)
    return rm.plain, rm.gt


def procedural(option: str, spec: str, default_seed: int) -> dict:
    """``procedural:KIND[:seed=N][:clutter=X]`` -> {kind, seed, clutter}; each field checked
    (``sim.spec.parse_procedural``, the loader's parser)."""
    try:
        return parse_procedural(spec, default_seed)
    except ValueError as e:
        fail(option, repr(spec), str(e))


def ros_map(option: str, path, cap: int, gt=None) -> MapInput:
    """A ROS map_server YAML: its fields, its image (read, sized, with free cells) and an optional
    colour-per-room ground truth of the same size holding at least one room."""
    from roomseg_jax.sim.image_io import ROS_FREE_THRESH, ROS_MODES, ros_free
    p = input_file(option, path, "an image or YAML file")
    meta = yaml_file(option, p)
    if not isinstance(meta, dict):
        fail(option, p, "expected a ROS map_server YAML (a mapping with image, resolution, origin)")
    for key in ("image", "resolution"):
        if key not in meta:
            fail(option, p, f"missing required field '{key}'")
    res = _number(option, p, meta, "resolution", positive=True)
    mode = meta.get("mode", "trinary")
    if mode not in ROS_MODES:
        fail(option, p, f"field mode={mode!r}: expected trinary, scale or raw")
    negate = meta.get("negate", 0)
    if negate not in (0, 1):
        fail(option, p, f"field negate={negate!r}: expected 0 or 1")
    free_thresh = _number(option, p, meta, "free_thresh", ROS_FREE_THRESH, 0.0, 1.0)
    _number(option, p, meta, "occupied_thresh", 0.65, 0.0, 1.0)
    origin = meta.get("origin", [0.0, 0.0, 0.0])
    if not (isinstance(origin, list) and 2 <= len(origin) <= 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin)):
        fail(option, p, f"field origin={origin!r}: expected [x, y, yaw] (numbers)")
    img_path = p.parent / str(meta["image"])
    img = image(f"{option} {p}: image", img_path, cap)
    scale = res / CELL_M
    shape = (max(1, round(img.shape[0] * scale)), max(1, round(img.shape[1] * scale)))
    _cap(option, p, *shape, cap, unit="cells")
    if not ros_free(img, meta).any():
        fail(option, p, f"no free cell in its image {img_path} (occupancy below free_thresh={free_thresh})")
    files = {"map": p, "image": img_path}
    n_rooms = None
    if gt is not None:
        n_rooms = colour_gt("--gt", gt, img, p)
        files["gt"] = Path(gt)
    return MapInput(spec=str(path), kind="yaml", files=files, shape=shape, n_gt_rooms=n_rooms)


def colour_gt(option: str, path, ref, map_path):
    """A colour-per-room ground truth (ROS / ROSE2): readable, the map's size, at least one room;
    returns how many room colours it holds."""
    import numpy as np

    from roomseg_jax.sim.image_io import read_colour
    p = input_file(option, path)
    try:
        img = read_colour(p, option)
    except (OSError, ValueError) as e:
        raise UsageError(one_line(e)) from None
    same_size(option, p, img, "--map", map_path, ref)
    code = img[..., 0].astype(np.int64) << 16 | img[..., 1].astype(np.int64) << 8 | img[..., 2]
    rooms = ~np.isin(code, [0, 0xFFFFFF, 0xCDCDCD, 0xFEFEFE])
    if not rooms.any():
        fail(option, p, "holds no room (expected one colour per room; black, white and gray are no room)")
    return int(np.unique(code[rooms]).size)


def is_grid_spec(spec: str) -> bool:
    """Whether ``spec`` (modifiers stripped) is a map only ``maps.load_map`` reads: ROSE2, a bag, ``.npy``."""
    from roomseg_jax.maps import rosbag
    bag = spec.partition(":")[0]   # BAG[:TOPIC[@TIME]]
    return (spec.startswith("rose2:") or Path(spec).suffix.lower() == ".npy"
            or Path(bag).suffix.lower() in rosbag.BAG_SUFFIXES or rosbag.is_bag(bag))


def grid_input(option: str, spec: str, cap: int, gt=None, furniture=None) -> MapInput:
    """A map of the one loader (``maps.load_map``: ROSE2 with its colour ground truth, a bag's
    OccupancyGrid, ``.npy`` values), with the robot-map modifiers (:func:`robot_grid`); the
    fingerprint hashes what was loaded (a ROS 2 bag is a folder)."""
    import hashlib

    import numpy as np

    from roomseg_jax.maps import load_map
    base, mods = split_map_modifiers(option, spec)
    try:
        grid = robot_grid(load_map(base, gt=gt, furniture=furniture, max_cells=cap), mods)
    except (ValueError, OSError) as e:
        raise UsageError(f"{option} {one_line(e)}") from None
    if grid.gt is not None and not (grid.gt[grid.free] > 0).any():
        fail("--gt", gt or base, "holds no room on the map's free space (one colour per room)")
    h = hashlib.sha256(repr((grid.shape, grid.resolution, grid.origin_xy)).encode())
    for a in (grid.free, grid.occupied, grid.gt):
        h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
    n_rooms = None if grid.gt is None else int(np.unique(grid.gt[grid.free & (grid.gt > 0)]).size)
    changed = _changed(mods)
    return MapInput(spec=spec, kind="grid", files={"gt": Path(gt)} if gt else {}, shape=grid.working_shape(),
                    n_gt_rooms=n_rooms, modifiers=changed, grid=grid, content=h.hexdigest())


def map_input(args, cap: int, allow_extras: bool = True) -> MapInput:
    """``--map`` with ``--furniture`` / ``--gt`` (run): every file checked, nothing decoded twice."""
    spec = args.map
    furniture, gt = getattr(args, "furniture", None), getattr(args, "gt", None)
    if spec.startswith("procedural:"):
        if furniture or gt:
            raise UsageError("--furniture / --gt do not apply to a procedural scene (it has its own rooms)")
        return MapInput(spec=spec, kind="procedural", procedural=procedural("--map", spec, args.seed))
    if is_grid_spec(split_map_modifiers("--map", spec)[0]):
        return grid_input("--map", spec, cap, gt, furniture)
    if Path(spec).suffix.lower() in (".yaml", ".yml"):
        if furniture:
            raise UsageError(f"--furniture {furniture}: applies to ipa PNG maps only, not to a YAML map")
        return ros_map("--map", spec, cap, gt)
    mods = map_modifiers("--map", spec)
    path = mods.pop("path")
    plain = image("--map", path, cap, "an image or YAML file")
    files = {"map": Path(path)}
    if furniture:
        furn = image("--furniture", furniture, cap)
        same_size("--furniture", furniture, furn, "--map", path, plain)
        files["furniture"] = Path(furniture)
    has_free("--map", path, plain)
    if furniture:
        furniture_leaves_floor("--furniture", furniture, furn, plain)
    rooms = None
    if gt:
        gt_gray = image("--gt", gt, cap)
        same_size("--gt", gt, gt_gray, "--map", path, plain)
        rooms = ipa_rooms("--gt", gt, gt_gray, plain >= FREE_GRAY, path)
        files["gt"] = Path(gt)
    n_rooms = None if rooms is None else room_count(rooms, plain >= FREE_GRAY)
    plain, rooms = robot_input(plain, rooms, mods)
    changed = _changed(mods)
    return MapInput(spec=spec, kind="ipa", files=files, gray=plain, gt_rooms=rooms, shape=plain.shape,
                    n_gt_rooms=n_rooms, modifiers=changed)


def scene_spec(option: str, spec: str, seed: int, cap: int) -> MapInput:
    """A ``--scene`` of ``roomseg render`` (``sim.maps_io.scene_from_spec``'s grammar): procedural,
    ``rose2:PATH[:gt=GT]``, a YAML, or an ipa PNG whose ``_furnitures`` / ``_gt_segmentation``
    files beside it are used (so they are checked too)."""
    if spec.startswith("procedural:"):
        return MapInput(spec=spec, kind="procedural", procedural=procedural(option, spec, seed))
    if spec.startswith("rose2:"):
        path, *opts = spec[len("rose2:"):].split(":gt=")
        gray = image(option, path, cap, "an image file")
        has_free(option, path, gray)
        if opts:
            colour_gt(option + " ...:gt=", opts[0], gray, path)
        return MapInput(spec=spec, kind="rose2", gray=gray, shape=gray.shape)
    if Path(spec).suffix.lower() in (".yaml", ".yml"):
        return ros_map(option, spec, cap)
    mods = map_modifiers(option, spec)
    path = mods["path"]
    plain = image(option, path, cap, "an image or YAML file (or procedural:KIND)")
    has_free(option, path, plain)
    stem = Path(path).with_suffix("")
    for suffix, what in (("_furnitures.png", "furnished map"), ("_gt_segmentation.png", "ground truth")):
        beside = Path(f"{stem}{suffix}")
        if beside.exists():
            other = image(f"{option} {spec}: its {what}", beside, cap)
            same_size(f"{option} {spec}: its {what}", beside, other, option, path, plain)
            if suffix.startswith("_gt"):
                ipa_rooms(f"{option} {spec}: its {what}", beside, other, plain >= FREE_GRAY, path)
            else:
                furniture_leaves_floor(f"{option} {spec}: its {what}", beside, other, plain)
    plain = robot_input(plain, None, mods)[0]
    return MapInput(spec=spec, kind="ipa", gray=plain, shape=plain.shape)


# ----------------------------------------------------------------------------- outputs
def out_file(option: str, path, exts: tuple[str, ...] | None = None) -> Path:
    """A file that can be written: not a folder, with one of ``exts``, in a writable (or creatable) folder."""
    p = Path(path)
    if p.is_dir():
        fail(option, p, "is a folder, expected a file name" + (f" ending {' / '.join(exts)}" if exts else ""))
    if exts is not None and p.suffix.lower() not in exts:
        fail(option, p, f"expected a file name ending {' / '.join(exts)}")
    if p.exists() and not os.access(p, os.W_OK):
        fail(option, p, "file is not writable")
    parent = p.parent
    if parent.exists() and not parent.is_dir():
        fail(option, p, f"cannot be written: {parent} is a file")
    check_creatable(option, p, parent, "written")
    return p


# ----------------------------------------------------------------------------- detector weights
def detector_weights(path=None) -> Path:
    """The detector weights that will be loaded (``path``, else ``$ROOMSEG_DETECTOR_WEIGHTS``, else the
    shipped ``detector/weights/door_detector.pt``), sha256-checked against the manifest beside them
    without importing torch (``detector.load`` checks again when it loads)."""
    if path is not None:
        option = "--weights"
    elif os.environ.get(WEIGHTS_ENV):
        option, path = WEIGHTS_ENV, os.environ[WEIGHTS_ENV]
    else:
        import importlib.util
        spec = importlib.util.find_spec("detector")
        if spec is None or not spec.origin:
            raise UsageError("the door detector package is not installed (needed by --door-source detector)")
        option, path = "detector weights", Path(spec.origin).parent / "weights" / "door_detector.pt"
    p = input_file(option, path, "a weights file (.pt)")
    manifest = p.parent / "manifest.json"
    if not manifest.is_file():
        fail(option, p, f"no manifest.json beside it ({manifest}) to verify it against")
    try:
        expected = json.loads(manifest.read_text()).get("sha256")
    except (OSError, ValueError, AttributeError):
        fail(option, p, f"its manifest {manifest} is not a readable JSON object")
    got = sha256_file(p)
    if got != expected:
        fail(option, p, f"fails verification: sha256 {got[:16]}... != manifest {str(expected)[:16]}... "
                        f"({manifest}); restore the shipped file (git checkout detector/weights) or retrain")
    return p


# ----------------------------------------------------------------------------- run fingerprints
def _plain(obj):
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def run_parts(m: MapInput, starts, seed: int, method: str) -> dict:
    """The fingerprint parts known before the configuration is resolved (so a different map, seed or
    starts is refused before jax is imported): the map by content, not by path. The folder rules
    (resume, --fresh, the manifest) are ``roomseg_jax.run_folder``'s."""
    if m.kind == "procedural":
        map_part = {"procedural": m.procedural}
    else:
        map_part = {role: sha256_file(p) for role, p in m.files.items()}
        if m.content is not None:   # a map read by the one loader: by what it holds
            map_part["content"] = m.content
        if m.modifiers:
            map_part["modifiers"] = m.modifiers
    return _plain({"map": map_part, "starts": starts, "seed": seed, "method": method})


def config_parts(tree: dict, door_source: str) -> dict:
    """The fingerprint parts of the resolved configuration tree (sha256 of its sorted JSON)."""
    blob = json.dumps(tree, sort_keys=True, default=str).encode()
    return {"config": hashlib.sha256(blob).hexdigest(), "door_source": door_source}


# ----------------------------------------------------------------------------- small parsers
def start_text(text: str) -> list[float]:
    """``X,Y[,THETA]`` (map metres, radians) -> floats, all finite."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        fail("--start", repr(text), "expected X,Y or X,Y,THETA (finite numbers: metres, radians)")
    return vals


def assignment(option: str, text: str) -> tuple[str, object]:
    """(dotted key, value) of ``KEY=VALUE``: a key of the configuration tree, the value read as a
    YAML scalar (``roomseg_jax.config.parse_assignment``); its type and range: :func:`config_tree`."""
    from roomseg_jax.config import ConfigError, parse_assignment
    key, sep, _ = text.partition("=")
    if not sep or not key.strip():
        fail(option, repr(text), "expected KEY=VALUE (e.g. frontier.eps_cells=5)")
    try:
        return parse_assignment(text)
    except ConfigError as e:
        fail(option, repr(text), str(e))


def config_tree(args, shorthand: dict):
    """The configuration a command would build (``--config``, then ``shorthand`` {dotted key: value}
    options, then ``--set``), built and so checked key, type and range before jax loads
    (``roomseg_jax.config`` imports no jax), and returned (a ``roomseg_jax.config.Config``). An error names
    the options that set the values it is about."""
    from roomseg_jax.config import Config, ConfigError, load_file, resolve_key
    given: dict = {}      # dotted key -> (option text, value)
    if getattr(args, "config", None):
        yaml_file("--config", args.config)
        try:
            flat = load_file(args.config)
        except ConfigError as e:
            fail("--config", args.config, str(e).removeprefix(f"--config {args.config}: "))
        given.update({".".join(resolve_key(k)): (f"--config {args.config}", v) for k, v in flat.items()})
    given.update({k: (None, v) for k, v in shorthand.items() if v is not None})
    for text in getattr(args, "overrides", None) or []:
        key, value = assignment("--set", text)
        given[key] = (f"--set {text}", value)
    try:
        config = Config().replace({k: v for k, (_, v) in given.items()})
    except ConfigError as e:
        raise UsageError(f"{_setters(given, str(e))}{e}") from None
    devices, have = config.runner.devices, cpu_device_count()
    if have is not None and devices > have:   # the message sharding.device_count gives once jax is up
        raise UsageError(f"--devices / runner.devices: runner.devices={devices}, but jax sees {have} local "
                         "device(s) (cpu); use 0 for all of them")
    budget, turn = config.runner.step_budget, config.env.turn_deg
    if budget is not None and turn:
        scan = int(round(360.0 / turn))
        if budget < scan:   # an episode begins with a full scan: the budget could not be kept
            options = [o for k, (o, _) in given.items() if k == "runner.step_budget" and o] or ["--max-steps"]
            option = options[-1] if options[-1].startswith("--set") else f"{options[-1]} {budget}"
            raise UsageError(f"{option}: expected a step budget of at least {scan} steps: every episode starts "
                             f"with a 360-degree scan of {scan} turns (env.turn_deg={turn:g})")
    return config


def _setters(given: dict, message: str) -> str:
    """"OPTION, ...: " of the options that set what a configuration error is about: the key of a type
    error ("config key K: ..."), else the keys of the section ("config section S: ...") whose names
    the message holds, else all of that section's; "" when none was given."""
    m = re.match(r"config (key|section) ([\w.]+):", message)
    if not m:
        return ""
    kind, where = m.groups()
    mine = {k: o for k, (o, _) in given.items()
            if o and (k == where if kind == "key" else k.rsplit(".", 1)[0] == where)}
    named = {k: o for k, o in mine.items() if re.search(rf"\b{k.rsplit('.', 1)[-1]}\b", message)}
    options = sorted(set((named or mine).values()))
    return ", ".join(options) + ": " if options else ""
