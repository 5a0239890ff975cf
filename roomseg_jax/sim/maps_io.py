"""Real building maps -> 2.5-D scenes: ipa PNG maps, ROS map_server YAML + PGM, ROSE2 maps.

Extrusion rule (``extrude``), which decides what the robot can see:
* every non-free cell of the plain map is a wall from the floor to the ceiling (2.5-2.8 m, seeded);
* cells that are obstacles in the furnished map but free in the plain one become furniture: each
  8-connected blob one piece of a seeded height in 0.4-1.1 m (standing on the floor);
* ground truth: rooms are the GT labels; free cells that no room covers (the GT's drawn boundary
  lines, dropped specks) are *cuts*. Each 8-connected cut whose extent is 0.5-1.3 m and whose two
  ends both touch walls, and that separates two rooms, is a narrow opening between walls: it gets a door frame (its cells become
  a lintel ``[2.0-2.1 m, ceiling]``, the wall cells touching it the jambs, all one DOOR_FRAME
  surface) and a door entry with its two end points. Wider cuts (a corridor split where no wall
  narrows) get no frame: nothing physical marks them. Cut cells then join the nearest room.
* without a GT, every 8-connected free component is one room.
* ``frames="geometry"`` (the ground-truth-free world, issue 41): the frames sit at the gaps that
  ``sim.openings`` finds in the free mask alone, some with an open door leaf (a DOOR_CLOSED line up
  to the lintel), and the floor colours follow the free components, not the GT rooms.
Maps are resampled (nearest neighbour) to ``CELL_M`` when their resolution differs.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy import ndimage

from roomseg_jax.metrics import ipa_gt_labels
from roomseg_jax.sim.image_io import ROS_MODES, read_colour, read_gray, ros_free  # the one reader of every command
from roomseg_jax.sim.scene import BAND_NONE, CELL_M, CEILING_SURFACE, NO_SURFACE, Scene, SurfaceKind, validate_scene
from roomseg_jax.sim.spec import parse_map_modifiers, parse_procedural

DOOR_MAX_M = 1.3          # a GT cut at most this long between walls is a door opening
DOOR_MIN_M = 0.5          # shorter cuts are GT drawing specks, not openings
FURNITURE_HEIGHT_M = (0.4, 1.1)
_EIGHT = np.ones((3, 3), bool)


def _read_colour(path) -> np.ndarray:
    return read_colour(path, "ground truth")


def _same_size(name: str, a: np.ndarray, ref_name: str, ref: np.ndarray) -> None:
    if a.shape[:2] != ref.shape[:2]:
        raise ValueError(f"{name} is {a.shape[1]}x{a.shape[0]} px but the map {ref_name} is "
                         f"{ref.shape[1]}x{ref.shape[0]} px: they must be the same size")


def _resample(a: np.ndarray, resolution_m: float) -> np.ndarray:
    if abs(resolution_m - CELL_M) < 1e-9:
        return a
    scale = resolution_m / CELL_M
    size = (max(1, round(a.shape[1] * scale)), max(1, round(a.shape[0] * scale)))
    return cv2.resize(a, size, interpolation=cv2.INTER_NEAREST)


def load_ipa(map_path, furnished_path=None, gt_path=None, seed: int = 0, *, robot: int = 0, robot_seed: int = 0,
             frames: str = "gt") -> Scene:
    """An ipa-style map (free >= 250, 0.05 m / px) with its optional furnished variant and GT;
    ``robot`` > 0: the robot-built version of level ``robot`` (``sim.robot_map.degrade``, seeded by
    ``robot_seed``; GT and furniture turned with it); ``frames``: see :func:`extrude`."""
    plain = read_gray(map_path)
    free = plain >= 250
    furniture = None
    if furnished_path is not None:
        furn = read_gray(furnished_path, "furnished map")
        _same_size(f"furnished map {furnished_path}", furn, str(map_path), plain)
        furniture = free & (furn < 250)
    gt = None
    if gt_path is not None:
        gt_img = read_gray(gt_path, "ground truth")
        _same_size(f"ground truth {gt_path}", gt_img, str(map_path), plain)
        gt = ipa_gt_labels(gt_img)
    if robot:
        from roomseg_jax.sim.robot_map import OCCUPIED, degrade
        rm = degrade(free, robot, robot_seed, furniture=furniture, gt=gt)
        free, gt = rm.plain >= 250, rm.gt
        furniture = None if furniture is None else free & (rm.furnished == OCCUPIED)  # shadows are unknown, not objects
    return extrude(free, furniture, gt, seed=seed, name=str(map_path), frames=frames)


def load_ros(yaml_path, gt_path=None, seed: int = 0) -> Scene:
    """A ROS map_server map: YAML (image, resolution, origin, negate, occupied_thresh, free_thresh,
    mode trinary | scale | raw) + image. Free = occupancy probability < free_thresh
    (``image_io.ros_free``); occupied and unknown are walls. ``gt_path``: optional colour-per-room
    image of the same size."""
    yaml_path = Path(yaml_path)
    if not yaml_path.is_file():
        raise FileNotFoundError(f"map file not found: {yaml_path}")
    try:
        meta = yaml.safe_load(yaml_path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{yaml_path}: not valid YAML ({e})") from e
    if not isinstance(meta, dict):
        raise ValueError(f"{yaml_path}: expected a mapping of map_server fields")
    for field in ("image", "resolution"):
        if field not in meta:
            raise ValueError(f"{yaml_path}: missing required field '{field}'")
    resolution = float(meta["resolution"])
    if resolution <= 0:
        raise ValueError(f"{yaml_path}: resolution must be positive, got {resolution}")
    img = read_gray(yaml_path.parent / str(meta["image"]), f"{yaml_path} image")
    mode = str(meta.get("mode", "trinary"))
    if mode not in ROS_MODES:
        raise ValueError(f"{yaml_path}: mode must be trinary, scale or raw, got {mode!r}")
    free = ros_free(img, meta)
    gt = _colour_rooms(gt_path, img, str(yaml_path)) if gt_path is not None else None
    free = _resample(free.astype(np.uint8), resolution).astype(bool)
    gt = None if gt is None else _resample(gt, resolution)
    origin = [float(v) for v in meta.get("origin", [0.0, 0.0, 0.0])[:2]]
    return extrude(free, None, gt, seed=seed, origin_m=origin, name=str(yaml_path))


def load_rose2(map_path, gt_path=None, seed: int = 0) -> Scene:
    """A ROSE2-style map (0 occupied, 205 unknown, 254 free; 0.05 m / px) with an optional
    colour-per-room ground truth (each room one colour; black, white and gray 205 are no room)."""
    img = read_gray(map_path)
    free = img >= 250
    gt = _colour_rooms(gt_path, img, str(map_path)) if gt_path is not None else None
    return extrude(free, None, gt, seed=seed, name=str(map_path))


def _colour_rooms(gt_path, ref: np.ndarray, ref_name: str) -> np.ndarray:
    """int32[H, W]: one label per distinct room colour (ignoring black, white and 205 gray)."""
    img = _read_colour(gt_path)
    _same_size(f"ground truth {gt_path}", img, ref_name, ref)
    code = img[..., 0].astype(np.int64) << 16 | img[..., 1].astype(np.int64) << 8 | img[..., 2]
    ignore = np.isin(code, [0, 0xFFFFFF, 0xCDCDCD, 0xFEFEFE])
    colours, inverse = np.unique(np.where(ignore, -1, code), return_inverse=True)
    labels = inverse.reshape(code.shape).astype(np.int32) + (0 if colours[0] == -1 else 1)
    return np.where(ignore, 0, labels).astype(np.int32)


def _cut_doors(free: np.ndarray, walls: np.ndarray, rooms: np.ndarray):
    """Narrow GT cuts between walls: list of (cells bool[H, W], jambs bool[H, W], end points)."""
    cuts, n = ndimage.label(free & (rooms == 0), structure=_EIGHT)
    doors = []
    for i, sl in enumerate(ndimage.find_objects(cuts), start=1):
        r0, c0 = sl[0].start, sl[1].start
        pad = (slice(max(r0 - 3, 0), sl[0].stop + 3), slice(max(c0 - 3, 0), sl[1].stop + 3))
        cells = cuts[pad] == i
        pts = np.argwhere(cells).astype(np.float64)
        centred = pts - pts.mean(0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0] if len(pts) > 1 else np.array([1.0, 0.0])
        proj = centred @ axis
        ends = pts[[proj.argmin(), proj.argmax()]]
        length_m = (proj.max() - proj.min() + 1) * CELL_M
        if not DOOR_MIN_M <= length_m <= DOOR_MAX_M:
            continue
        touching = np.unique(rooms[pad][ndimage.binary_dilation(cells, structure=_EIGHT, iterations=2)])
        if np.count_nonzero(touching) < 2:      # a boundary separates two rooms
            continue
        local_walls = walls[pad]
        near_wall = [local_walls[max(int(r) - 2, 0):int(r) + 3, max(int(c) - 2, 0):int(c) + 3].any() for r, c in ends]
        if not all(near_wall):
            continue
        jambs = ndimage.binary_dilation(cells, structure=_EIGHT, iterations=2) & local_walls
        full_cells = np.zeros(free.shape, bool)
        full_jambs = np.zeros(free.shape, bool)
        full_cells[pad] = cells
        full_jambs[pad] = jambs
        offset = np.array([pad[0].start, pad[1].start], np.float64)
        (ra, ca), (rb, cb) = ends + offset + 0.5
        doors.append((full_cells, full_jambs, [ra, ca, rb, cb]))
    return doors


def extrude(free, furniture=None, gt=None, *, seed: int = 0, origin_m=(0.0, 0.0), name: str = "map",
            frames: str = "gt") -> Scene:
    """2-D map (free bool[H, W], furniture bool[H, W] or None, GT int32[H, W] or None) -> Scene.

    ``frames``: ``"gt"`` (door frames at the GT's narrow cuts) or ``"geometry"`` (at the map's own
    gaps, never reading the GT). See the module docstring for the rule. Raises ValueError for a map
    with no free cell."""
    free = np.asarray(free, bool)
    if not free.any():
        raise ValueError(f"{name}: the map has no free cell")
    H, W = free.shape
    rng = np.random.default_rng(seed)
    ceiling = float(rng.uniform(2.5, 2.8))
    door_top = float(rng.uniform(2.0, 2.1))
    if gt is None:
        rooms, _ = ndimage.label(free, structure=_EIGHT)
    else:
        rooms = np.where(free, np.asarray(gt, np.int32), 0)
        if not rooms.any():
            raise ValueError(f"{name}: the ground truth covers no free cell of the map")
    walls = ~free
    kind, rgb, door_of = [SurfaceKind.NONE, SurfaceKind.CEILING], [(0, 0, 0), (0.95, 0.95, 0.95)], [-1, -1]
    band_surface = [NO_SURFACE, CEILING_SURFACE]

    def add(k, colour, door=-1, bs=NO_SURFACE):
        kind.append(int(k)); rgb.append(tuple(np.clip(colour, 0, 1))); door_of.append(door)  # noqa: E702
        band_surface.append(bs)
        return len(kind) - 1

    wall_rgb = np.array([0.9, 0.89, 0.85]) + rng.normal(0, 0.04, 3)
    wall = add(SurfaceKind.WALL, wall_rgb)
    top = np.where(walls, ceiling, 0.0).astype(np.float32)
    bottom = np.zeros((H, W), np.float32)
    surface = np.where(walls, wall, NO_SURFACE).astype(np.int32)
    doors = []
    frame_rgb = wall_rgb if rng.random() < 0.4 else np.array([0.95, 0.95, 0.93]) - rng.uniform(0, 0.5)
    openings = _cut_doors(free, walls, rooms) if frames == "gt" else _geometry_openings(free, seed, frames)
    for cells, jambs, ends in openings:
        frame = add(SurfaceKind.DOOR_FRAME, frame_rgb + rng.normal(0, 0.02, 3), door=len(doors))
        top[cells], bottom[cells], surface[cells | jambs] = ceiling, door_top, frame
        doors.append(ends)
    if frames == "geometry":
        from roomseg_jax.sim.openings import door_leaves
        leaves = door_leaves(free, openings, seed) & (top == 0)
        top[leaves], surface[leaves] = door_top, add(SurfaceKind.DOOR_CLOSED, frame_rgb * 0.8)
    if furniture is not None:
        blobs, n = ndimage.label(np.asarray(furniture, bool) & free & (bottom == 0), structure=_EIGHT)
        heights = rng.uniform(*FURNITURE_HEIGHT_M, n + 1).astype(np.float32)
        ids = np.array([0] + [add(SurfaceKind.FURNITURE, rng.uniform(0.2, 0.8, 3)) for _ in range(n)], np.int32)
        top = np.where(blobs > 0, heights[blobs], top)
        surface = np.where(blobs > 0, ids[blobs], surface)
    passable = (top <= 0) | (bottom >= 1.8)
    if not passable.any():
        raise ValueError(f"{name}: the furniture covers every free cell of the map: no floor is left for the robot")
    _, (ir, ic) = ndimage.distance_transform_edt(rooms == 0, return_indices=True)
    nearest = rooms[ir, ic]
    # one renumbering (1..N in id order) for the passable cells and the floor under the others: a
    # room with no passable cell (a free pocket that furniture fills) gets no id, its floor the first's
    present = np.unique(nearest[passable & (nearest > 0)])
    lut = np.zeros(int(nearest.max()) + 1, np.int32)
    lut[present] = np.arange(1, len(present) + 1)
    room = np.where(passable, lut[nearest], 0).astype(np.int32)
    if frames == "geometry":    # floor colours that follow the GT rooms would show the boundaries
        floor_of, n_floors = ndimage.label(free, structure=_EIGHT)
    else:
        floor_of, n_floors = np.where(room > 0, room, lut[nearest]), int(room.max())
    floor_ids = np.array([0] + [add(SurfaceKind.FLOOR, np.array([0.6, 0.5, 0.4]) + rng.normal(0, 0.08, 3))
                                for _ in range(n_floors)], np.int32)
    floor = floor_ids[floor_of]
    S = len(kind)
    scene = Scene(
        top_m=top, bottom_m=bottom, surface=surface, floor_surface=np.where(floor > 0, floor, floor_ids[1]),
        room=room, valid=np.ones((H, W), bool), surface_kind=np.asarray(kind, np.int32),
        surface_rgb=np.asarray(rgb, np.float32), surface_door=np.asarray(door_of, np.int32),
        band_m=np.tile(np.array([-BAND_NONE, BAND_NONE], np.float32), (S, 1)),
        band_surface=np.asarray(band_surface, np.int32),
        doors=np.asarray(doors, np.float32).reshape(-1, 4), door_open=np.ones(len(doors), bool),
        door_valid=np.ones(len(doors), bool), ceiling_m=np.float32(ceiling),
        style=np.asarray([rng.uniform(0.05, 0.2), rng.uniform(0.01, 0.04), rng.uniform(0.03, 0.1)], np.float32),
        origin_m=np.asarray(origin_m, np.float32))
    validate_scene(scene)
    return scene


def _geometry_openings(free, seed: int, frames: str):
    if frames != "geometry":
        raise ValueError(f"frames must be 'gt' or 'geometry', got {frames!r}")
    from roomseg_jax.sim.openings import framed_openings
    return framed_openings(free, seed)


def scene_from_spec(spec: str, seed: int = 0) -> Scene:
    """A scene from a text spec (the CLI's ``--scene`` / ``--map``):
    ``procedural:apartment|office[:seed=N][:clutter=X]`` (``sim.spec.parse_procedural``; ``seed`` where
    the spec gives none); ``PATH.png`` (ipa map; ``NAME_furnitures.png`` and ``NAME_gt_segmentation.png``
    beside it are used when present; modifiers ``:robot=L:seed=N:frames=gt|geometry``,
    ``sim.spec.parse_map_modifiers``); ``PATH.yaml`` (ROS map_server); ``rose2:PATH[:gt=GT]``."""
    if spec.startswith("procedural:"):
        from roomseg_jax.sim.generator import generate
        try:
            p = parse_procedural(spec, seed)
        except ValueError as e:
            raise ValueError(f"scene spec {spec!r}: {e}") from None
        return generate(p["seed"], p["kind"], p["clutter"])
    if spec.startswith("rose2:"):
        path, *opts = spec[len("rose2:"):].split(":gt=")
        return load_rose2(path, opts[0] if opts else None, seed=seed)
    try:
        mods = parse_map_modifiers(spec)
    except ValueError as e:
        raise ValueError(f"scene spec {spec!r}: {e}") from None
    path = Path(mods["path"])
    if path.suffix.lower() in (".yaml", ".yml"):
        return load_ros(path, seed=seed)
    stem = path.with_suffix("")
    furnished = Path(f"{stem}_furnitures.png")
    gt = Path(f"{stem}_gt_segmentation.png")
    return load_ipa(path, furnished if furnished.is_file() else None, gt if gt.is_file() else None, seed=seed,
                    robot=mods["robot"], robot_seed=mods["seed"], frames=mods["frames"])
