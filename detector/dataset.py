"""Door data set rendered from the embedded world: views, boxes from surface ids, seeded splits.

Every view comes from a scene seed and a pose; nothing is downloaded. Boxes come from the
renderer's per-pixel surface ids: a pixel belongs to door ``d`` when its surface kind is
``DOOR_FRAME`` (open door: jambs and lintel; the frame around a closed leaf) or ``DOOR_CLOSED``
and ``surface_door == d``; the door's box is the bounding box of its pixels, labelled 0 (open) or 1
(closed) from ``scene.door_open``. Boxes too small to judge (slivers, doors far away or cut by the
image edge) are kept as *ignored*: they count neither as hits nor as misses in AP.

Poses mix three kinds: facing a door (open or closed) from 1-4.5 m, facing a hard negative
(wardrobes, dark panels, windows = DISTRACTOR; furniture and the gaps between it = FURNITURE)
from 0.8-3.5 m, and uniformly random (like the views of a scan). Splits are disjoint by scene seed:
test scenes are never seen in training.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
from scipy import ndimage

from roomseg_jax.kernels.camera import CameraIntrinsics

CACHE_DIR = Path(__file__).resolve().parent.parent / "runs" / "detector_data"  # git-ignored (/runs/)
ROBOT_CLEARANCE_CELLS = 4          # 0.18 m robot radius, rounded up
MIN_BOX_W, MIN_BOX_H, MIN_BOX_PX = 8, 16, 60   # smaller boxes are ignored (edge-on slivers, far doors)
EDGE_MIN_W = 12                    # a box cut by the left / right image edge needs this width

# scene seeds of each split (disjoint); ``experiments.train_detector`` records them in the manifest
SPLIT_SEEDS = {
    "train": list(range(1000, 1200)),
    "val": list(range(5000, 5024)),   # 24 scenes: enough hard negatives to set the operating point
    "test": list(range(9000, 9024)),
}


@dataclasses.dataclass
class ViewSet:
    """Rendered views with their boxes. N views of ``h x w`` pixels."""

    images: np.ndarray          # uint8[N, h, w, 3]
    depth: np.ndarray | None    # float32[N, h, w] planar depth, metres (None when not kept)
    boxes: list[np.ndarray]     # N x float32[k, 4] xyxy pixels
    labels: list[np.ndarray]    # N x int64[k] (0 open, 1 closed)
    ignore: list[np.ndarray]    # N x bool[k] too small to judge
    hard_negative: np.ndarray   # bool[N] no open-door pixel, and a distractor / furniture in view
    scene_seed: np.ndarray      # int64[N]
    source: np.ndarray          # str[N] "procedural" | "ipa:<map name>"

    def __len__(self) -> int:
        return len(self.images)

    def subset(self, idx) -> "ViewSet":
        idx = np.asarray(idx)
        pick = lambda xs: [xs[i] for i in idx]  # noqa: E731
        return ViewSet(self.images[idx], None if self.depth is None else self.depth[idx],
                       pick(self.boxes), pick(self.labels), pick(self.ignore), self.hard_negative[idx],
                       self.scene_seed[idx], self.source[idx])

    @staticmethod
    def concat(sets: list["ViewSet"]) -> "ViewSet":
        keep_depth = all(s.depth is not None for s in sets)
        return ViewSet(np.concatenate([s.images for s in sets]),
                       np.concatenate([s.depth for s in sets]) if keep_depth else None,
                       sum((s.boxes for s in sets), []), sum((s.labels for s in sets), []),
                       sum((s.ignore for s in sets), []), np.concatenate([s.hard_negative for s in sets]),
                       np.concatenate([s.scene_seed for s in sets]), np.concatenate([s.source for s in sets]))


def procedural_scene(seed: int):
    """The scene of a seed: apartment or office, clutter 0.2-1.0, both drawn from the seed."""
    from roomseg_jax.sim.generator import generate
    rng = np.random.default_rng([seed, 7])
    kind = "office" if rng.random() < 0.35 else "apartment"
    return generate(int(seed), kind, float(rng.uniform(0.2, 1.0)))


# ----------------------------------------------------------------------------------------- poses
def _clear_cells(scene) -> np.ndarray:
    from roomseg_jax.sim.scene import passable
    free = np.asarray(passable(scene))
    return np.argwhere(ndimage.distance_transform_edt(free) > ROBOT_CLEARANCE_CELLS)


def _facing(rng, clear: np.ndarray, target: np.ndarray, d_lo: float, d_hi: float, jitter: float):
    """A clear cell at d_lo..d_hi cells from target, heading at it (+- jitter rad); None if none."""
    d = np.hypot(*(clear + 0.5 - target).T)
    ok = np.flatnonzero((d >= d_lo) & (d <= d_hi))
    if len(ok) == 0:
        return None
    pos = clear[rng.choice(ok)] + 0.5
    head = np.arctan2(target[0] - pos[0], target[1] - pos[1]) + rng.normal(0, jitter)
    return np.array([pos[0], pos[1], head], np.float32)


def sample_poses(scene, rng: np.random.Generator, n: int, cell_m: float = 0.05) -> np.ndarray:
    """float32[n, 3] poses (row, col, heading): ~40 % facing doors, ~30 % hard negatives, rest random."""
    from roomseg_jax.sim.scene import SurfaceKind
    clear = _clear_cells(scene)
    doors = np.asarray(scene.doors)[np.asarray(scene.door_valid)]
    kinds = np.asarray(scene.surface_kind)[np.asarray(scene.surface)]
    negatives = np.argwhere((kinds == SurfaceKind.DISTRACTOR) | (kinds == SurfaceKind.FURNITURE)) + 0.5
    poses = []
    while len(poses) < n:
        u, pose = rng.random(), None
        if u < 0.4 and len(doors):
            d = doors[rng.integers(len(doors))]
            pose = _facing(rng, clear, 0.5 * (d[:2] + d[2:]), 1.0 / cell_m, 4.5 / cell_m, 0.35)
        elif u < 0.7 and len(negatives):
            pose = _facing(rng, clear, negatives[rng.integers(len(negatives))], 0.8 / cell_m, 3.5 / cell_m, 0.3)
        if pose is None:
            rc = clear[rng.integers(len(clear))] + 0.5
            pose = np.array([rc[0], rc[1], rng.uniform(-np.pi, np.pi)], np.float32)
        poses.append(pose)
    return np.stack(poses).astype(np.float32)


# ---------------------------------------------------------------------------------------- boxes
def boxes_from_surface(sid: np.ndarray, surface_kind: np.ndarray, surface_door: np.ndarray,
                       door_open: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One view's surface ids int32[h,w] -> (boxes float32[k,4] xyxy px, labels int64[k], ignore bool[k])."""
    from roomseg_jax.sim.scene import SurfaceKind
    h, w = sid.shape
    kind, door = surface_kind[sid], surface_door[sid]
    is_door = ((kind == SurfaceKind.DOOR_FRAME) | (kind == SurfaceKind.DOOR_CLOSED)) & (door >= 0)
    boxes, labels, ignore = [], [], []
    for d in np.unique(door[is_door]):
        rows, cols = np.nonzero(is_door & (door == d))
        x0, x1, y0, y1 = cols.min(), cols.max() + 1, rows.min(), rows.max() + 1
        bw, bh = x1 - x0, y1 - y0
        cut = (x0 == 0 or x1 == w) and bw < EDGE_MIN_W
        boxes.append((x0, y0, x1, y1))
        labels.append(0 if door_open[d] else 1)
        ignore.append(bool(bw < MIN_BOX_W or bh < MIN_BOX_H or len(rows) < MIN_BOX_PX or cut))
    return (np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(labels, np.int64),
            np.asarray(ignore, bool))


def is_hard_negative(sid: np.ndarray, surface_kind: np.ndarray, surface_door: np.ndarray,
                     door_open: np.ndarray) -> bool:
    """No pixel of an open door, and >= 5 % distractor pixels or >= 20 % furniture pixels."""
    from roomseg_jax.sim.scene import SurfaceKind
    kind, door = surface_kind[sid], surface_door[sid]
    open_px = (door >= 0) & np.asarray(door_open, bool)[np.maximum(door, 0)] & (kind == SurfaceKind.DOOR_FRAME)
    if open_px.any():
        return False
    return bool((kind == SurfaceKind.DISTRACTOR).mean() >= 0.05 or (kind == SurfaceKind.FURNITURE).mean() >= 0.20)


# ------------------------------------------------------------------------------------- rendering
def _bucket(n: int, step: int) -> int:
    return int(-(-n // step) * step)


def _padded_arrays(scene):
    """RenderArrays padded to one fixed size (>= 320 x 384 cells, >= 64 surface rows; larger scenes
    to multiples of 64 / 32): the jitted renderer compiles once for all procedural scenes."""
    from roomseg_jax.kernels.render import RenderArrays
    a = scene.render_arrays()
    H, W = scene.shape
    Hb, Wb, S = max(_bucket(H, 64), 320), max(_bucket(W, 64), 384), int(np.asarray(a.surface_rgb).shape[0])
    Sb = max(_bucket(S, 32), 64)
    ceil = float(np.asarray(a.ceiling_m))
    grid = lambda x, v: np.pad(np.asarray(x), ((0, Hb - H), (0, Wb - W)), constant_values=v)  # noqa: E731
    rows = lambda x, v: np.pad(np.asarray(x), [(0, Sb - S)] + [(0, 0)] * (np.ndim(x) - 1), constant_values=v)  # noqa: E731
    return RenderArrays(top_m=grid(a.top_m, ceil), bottom_m=grid(a.bottom_m, 0.0), surface=grid(a.surface, 0),
                        floor_surface=grid(a.floor_surface, 0), surface_rgb=rows(a.surface_rgb, 0.0),
                        band_m=rows(a.band_m, 1e3), band_surface=rows(a.band_surface, 0),
                        ceiling_m=np.float32(ceil), style=np.asarray(a.style, np.float32))


_RENDER = {}


def render_views(scene, poses: np.ndarray, camera: CameraIntrinsics = CameraIntrinsics()):
    """(rgb uint8[n,h,w,3], depth float32[n,h,w], surface int32[n,h,w]) for poses float32[n,3]."""
    import jax
    from roomseg_jax.kernels.render import render_rgbd
    if camera not in _RENDER:
        _RENDER[camera] = jax.jit(jax.vmap(lambda a, p: render_rgbd(a, p, camera), in_axes=(None, 0)))
    rgb, depth, sid = _RENDER[camera](_padded_arrays(scene), np.asarray(poses, np.float32))
    return np.asarray(rgb), np.asarray(depth), np.asarray(sid)


def scene_views(scene, seed: int, n_views: int, source: str = "procedural",
                camera: CameraIntrinsics = CameraIntrinsics(), keep_depth: bool = False) -> ViewSet:
    """n_views rendered views of one scene with their boxes (poses drawn from ``seed``)."""
    rng = np.random.default_rng([seed, 11])
    poses = sample_poses(scene, rng, n_views)
    rgb, depth, sid = render_views(scene, poses, camera)
    kind, door = np.asarray(scene.surface_kind), np.asarray(scene.surface_door)
    dopen = np.asarray(scene.door_open)
    if len(dopen) == 0:
        dopen = np.zeros(1, bool)
    per_view = [boxes_from_surface(s, kind, door, dopen) for s in sid]
    hard = np.array([is_hard_negative(s, kind, door, dopen) for s in sid], bool)
    return ViewSet(rgb, depth if keep_depth else None, [p[0] for p in per_view], [p[1] for p in per_view],
                   [p[2] for p in per_view], hard, np.full(n_views, seed, np.int64),
                   np.full(n_views, source, dtype=object))


def build_split(seeds: list[int], views_per_scene: int, cache: bool = True, log=print) -> ViewSet:
    """Views of the procedural scenes ``seeds`` (cached as .npz under ``CACHE_DIR``, keyed by content)."""
    key = hashlib.sha256(json.dumps([seeds, views_per_scene, MIN_BOX_W, MIN_BOX_H, MIN_BOX_PX,
                                     EDGE_MIN_W, _generator_fingerprint()]).encode()).hexdigest()[:16]
    path = CACHE_DIR / f"views_{key}.npz"
    if cache and path.is_file():
        return _load(path)
    sets = []
    for i, seed in enumerate(seeds):
        sets.append(scene_views(procedural_scene(seed), seed, views_per_scene))
        if (i + 1) % 10 == 0:
            log(f"[data] {i + 1}/{len(seeds)} scenes rendered")
    out = ViewSet.concat(sets)
    if cache:
        _save(path, out)
    return out


def _generator_fingerprint() -> str:
    """Hash of the world's generator and renderer sources: a changed world invalidates the cache."""
    import roomseg_jax.kernels.render as r
    import roomseg_jax.sim.generator as g
    return hashlib.sha256(Path(g.__file__).read_bytes() + Path(r.__file__).read_bytes()).hexdigest()[:16]


def _save(path: Path, v: ViewSet) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = np.array([len(b) for b in v.boxes], np.int64)
    cat = lambda xs, shape, dt: np.concatenate(xs).astype(dt) if len(xs) else np.zeros(shape, dt)  # noqa: E731
    np.savez(path, images=v.images, counts=counts, boxes=cat(v.boxes, (0, 4), np.float32),
             labels=cat(v.labels, (0,), np.int64), ignore=cat(v.ignore, (0,), bool),
             hard_negative=v.hard_negative, scene_seed=v.scene_seed, source=v.source.astype(str))


def _load(path: Path) -> ViewSet:
    z = np.load(path)
    split = np.cumsum(z["counts"])[:-1]
    return ViewSet(z["images"], None, np.split(z["boxes"], split), np.split(z["labels"], split),
                   np.split(z["ignore"], split), z["hard_negative"], z["scene_seed"],
                   z["source"].astype(object))
