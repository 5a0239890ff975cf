"""The 2.5-D scene: per-cell occupied height intervals, surfaces with materials, doors, GT rooms.

A scene is a grid of ``CELL_M`` (5 cm) cells. Every cell holds at most ONE occupied height interval
``[bottom_m, top_m]`` (``top_m == 0``: empty). The renderer relies on one rule, checked by
``validate_scene``: an occupied cell either stands on the floor (``bottom_m == 0``: walls,
furniture, closed door leaves) or hangs from the ceiling (``top_m == ceiling_m``: lintels over open
doors). So a camera sees through a door opening below its lintel and over low furniture.

Surfaces: ``surface[r, c]`` names the object of a cell (a row of the surface tables); floor cells
name their floor material in ``floor_surface``. Fixed rows: 0 = none, 1 = ceiling. A surface may
carry a height band: a hit outside ``[band_lo_m, band_hi_m]`` is shown as ``band_surface`` instead
(a closed door leaf below the wall above it, a window or a dark panel set in a wall).
"""

from __future__ import annotations

import enum
import math
from typing import Sequence

import chex
import jax.numpy as jnp
import numpy as np

from roomseg_jax.kernels.render import RenderArrays
from roomseg_jax.sim.grid import CELL_M as CELL_M   # re-exported: the scene's cell size

NO_SURFACE = 0          # surface row of "nothing"
CEILING_SURFACE = 1     # surface row of the ceiling
CLEARANCE_M = 1.8       # an overhead object with bottom_m >= this does not block the robot
BAND_NONE = 1.0e3       # band_hi_m of surfaces without a height band


class SurfaceKind(enum.IntEnum):
    """What a surface is (``surface_kind``): the class a pixel's surface id resolves to."""

    NONE = 0
    FLOOR = 1
    CEILING = 2
    WALL = 3
    DOOR_FRAME = 4    # open door: lintel and jambs
    DOOR_CLOSED = 5   # the leaf of a closed door (seen, not passable)
    FURNITURE = 6
    DISTRACTOR = 7    # door-like hard negatives: wardrobes, dark panels, windows


@chex.dataclass(frozen=True)
class Scene:
    """One scene (a batch has a leading axis B on every field, after ``stack_scenes``)."""

    top_m: chex.Array          # float32[H, W] top of the occupied interval, metres (0: empty cell)
    bottom_m: chex.Array       # float32[H, W] bottom of the occupied interval, metres
    surface: chex.Array        # int32[H, W] surface row of the cell's object (0: none)
    floor_surface: chex.Array  # int32[H, W] surface row of the floor material under the cell
    room: chex.Array           # int32[H, W] ground-truth room id 1..N of every free cell, 0 elsewhere
    valid: chex.Array          # bool[H, W] inside the scene (False on padding)
    surface_kind: chex.Array   # int32[S] SurfaceKind of each surface row
    surface_rgb: chex.Array    # float32[S, 3] base colour in [0, 1]
    surface_door: chex.Array   # int32[S] door index of the surface, -1 if not a door
    band_m: chex.Array         # float32[S, 2] (lo, hi) height band in metres; outside -> band_surface
    band_surface: chex.Array   # int32[S] surface row shown outside the band
    doors: chex.Array          # float32[D, 4] (r0, c0, r1, c1) jamb end points, cells
    door_open: chex.Array      # bool[D] open (passable) or closed
    door_valid: chex.Array     # bool[D] False on padding rows
    ceiling_m: chex.Array      # float32[] ceiling height, metres
    style: chex.Array          # float32[3] (texture amplitude, pixel noise amplitude, light falloff 1/m)
    origin_m: chex.Array       # float32[2] map_server (x, y) of the lower-left corner of cell (H-1, 0), metres

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.top_m.shape[-2:])

    def render_arrays(self) -> RenderArrays:
        """The arrays the renderer kernel reads (kernels know nothing of Scene)."""
        return RenderArrays(top_m=self.top_m, bottom_m=self.bottom_m, surface=self.surface,
                            floor_surface=self.floor_surface, surface_rgb=self.surface_rgb,
                            band_m=self.band_m, band_surface=self.band_surface,
                            ceiling_m=self.ceiling_m, style=self.style)


def passable(scene: Scene) -> chex.Array:
    """bool[..., H, W]: cells the robot may stand on (before inflation by its radius)."""
    empty = scene.top_m <= 0.0
    overhead = scene.bottom_m >= CLEARANCE_M
    return scene.valid & (empty | overhead)


def obstacle_2d(scene: Scene) -> chex.Array:
    """bool[..., H, W]: cells that block the robot (walls, furniture, closed doors, padding)."""
    return ~passable(scene)


def validate_scene(scene: Scene) -> None:
    """Raises ValueError when a host-side (unbatched) scene breaks the renderer's rules."""
    top = np.asarray(scene.top_m)
    bottom = np.asarray(scene.bottom_m)
    ceiling = float(scene.ceiling_m)
    occ = top > 0
    standing = bottom <= 0
    hanging = np.abs(top - ceiling) <= 1e-4
    bad = occ & ~(standing | hanging)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ValueError(f"scene cell ({r}, {c}) floats: [{bottom[r, c]}, {top[r, c]}] m neither "
                         f"stands on the floor nor hangs from the ceiling ({ceiling} m)")
    low = occ & ~standing & (bottom < CLEARANCE_M)
    if low.any():
        r, c = np.argwhere(low)[0]
        raise ValueError(f"scene cell ({r}, {c}) hangs down to {bottom[r, c]} m: hanging cells must start at "
                         f">= {CLEARANCE_M} m (above the camera; the renderer relies on it)")
    if (occ & (bottom >= top)).any():
        raise ValueError("scene has occupied cells with bottom_m >= top_m")
    n_surf = scene.surface_kind.shape[0]
    if np.asarray(scene.surface).max(initial=0) >= n_surf or np.asarray(scene.floor_surface).max(initial=0) >= n_surf:
        raise ValueError(f"surface ids exceed the surface table ({n_surf} rows)")
    free = np.asarray(passable(scene))
    if not free.any():
        raise ValueError("scene has no free cell")
    room = np.asarray(scene.room)
    if (free & (room <= 0)).any() or (~free & (room > 0)).any():
        raise ValueError("ground-truth room ids must cover exactly the free cells")


def _pad(a: np.ndarray, shape: tuple[int, ...], value) -> np.ndarray:
    out = np.full(shape, value, dtype=a.dtype)
    out[tuple(slice(0, n) for n in a.shape)] = a
    return out


def pad_scene(s: Scene, H: int, W: int, S: int | None = None, D: int | None = None) -> Scene:
    """One scene padded to ``H x W`` cells, S surface rows and D door rows (NumPy arrays).

    Padding cells are walls from floor to ceiling (``valid`` False, surface 0, room 0); padding
    surface rows are kind NONE, padding door rows have ``door_valid`` False."""
    n = np.asarray
    S = S or s.surface_kind.shape[0]
    D = D or max(s.doors.shape[0], 1)
    if H < s.shape[0] or W < s.shape[1] or S < s.surface_kind.shape[0] or D < s.doors.shape[0]:
        raise ValueError(f"cannot pad a {s.shape} scene to {H}x{W}")
    ceil = float(s.ceiling_m)
    return Scene(
        top_m=_pad(n(s.top_m), (H, W), np.float32(ceil)),
        bottom_m=_pad(n(s.bottom_m), (H, W), np.float32(0)),
        surface=_pad(n(s.surface), (H, W), np.int32(NO_SURFACE)),
        floor_surface=_pad(n(s.floor_surface), (H, W), np.int32(NO_SURFACE)),
        room=_pad(n(s.room), (H, W), np.int32(0)),
        valid=_pad(n(s.valid), (H, W), False),
        surface_kind=_pad(n(s.surface_kind), (S,), np.int32(SurfaceKind.NONE)),
        surface_rgb=_pad(n(s.surface_rgb), (S, 3), np.float32(0)),
        surface_door=_pad(n(s.surface_door), (S,), np.int32(-1)),
        band_m=_pad(n(s.band_m), (S, 2), np.float32(-BAND_NONE)),
        band_surface=_pad(n(s.band_surface), (S,), np.int32(NO_SURFACE)),
        doors=_pad(n(s.doors).reshape(-1, 4), (D, 4), np.float32(0)),
        door_open=_pad(n(s.door_open), (D,), False),
        door_valid=_pad(n(s.door_valid), (D,), False),
        ceiling_m=n(s.ceiling_m), style=n(s.style), origin_m=n(s.origin_m))


def bucket_size(n: int, per_octave: int) -> int:
    """The smallest size >= ``n`` on a ladder of ``per_octave`` geometric steps per doubling (sizes
    ``2^k * (1 + i / per_octave)``, rounded up to a multiple of 16); ``per_octave`` 0: ``n`` itself.
    With 4 steps a grid grows by at most 25 % per side, and maps of many sizes share a few shapes
    (each shape compiles the rollout and the wavefront once)."""
    if per_octave <= 0 or n <= 16:
        return max(int(n), 1) if per_octave <= 0 else 16
    base = 1 << (int(n - 1).bit_length() - 1)          # largest power of two below n
    for i in range(1, per_octave + 1):
        size = -(-int(math.ceil(base * (1 + i / per_octave))) // 16) * 16
        if size >= n:
            return size
    return -(-2 * base // 16) * 16


def bucket_shape(shape: tuple[int, int], per_octave: int) -> tuple[int, int]:
    """(H, W) of a grid padded to its size bucket (:func:`bucket_size` per side)."""
    return tuple(bucket_size(int(n), per_octave) for n in shape)


def stack_scenes(scenes: Sequence[Scene], shape: tuple[int, int] | None = None) -> Scene:
    """Pads scenes to the largest H, W, S, D (``pad_scene``) and stacks them on a new leading axis B.

    ``shape`` (H, W): pad the grids to at least this (a size bucket); the surface and door tables are
    then padded to a power of two too, so that scenes of a bucket share one compiled program."""
    if not scenes:
        raise ValueError("stack_scenes needs at least one scene")
    H = max(s.shape[0] for s in scenes)
    W = max(s.shape[1] for s in scenes)
    S = max(s.surface_kind.shape[0] for s in scenes)
    D = max(max(s.doors.shape[0] for s in scenes), 1)
    if shape is not None:
        H, W = max(H, int(shape[0])), max(W, int(shape[1]))
        S, D = 1 << (S - 1).bit_length(), 1 << (D - 1).bit_length()
    padded = [pad_scene(s, H, W, S, D) for s in scenes]
    return Scene(**{k: jnp.asarray(np.stack([np.asarray(p[k]) for p in padded])) for k in padded[0].keys()})


def unstack_scene(batch: Scene, i: int) -> Scene:
    """Item ``i`` of a stacked batch (still padded)."""
    return Scene(**{k: v[i] for k, v in batch.items()})
