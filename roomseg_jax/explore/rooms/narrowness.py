"""How narrow a candidate passage is against the space beside it (``passages``, step 3): the
inscribed radii of the cut's two sides within reach of it along the free space, and the ratio
tests a cut must pass (clearly narrower than the room beyond it, not a niche on the other side).
Geometry in cells.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from roomseg_jax.morphology import draw_segment
from roomseg_jax.sim.scene import CELL_M

if TYPE_CHECKING:
    from roomseg_jax.explore.rooms.passages import Passage, PassageParams

_EIGHT = np.ones((3, 3), bool)


def local_radii(free: np.ndarray, dt: np.ndarray, pas: "Passage", reach: float, thickness: int,
                 memo: dict | None = None):
    """Inscribed radii (cells) of the two sides of a cut within ``reach`` cells of it along the free
    space (geodesic), or None where the cut does not separate its neighbourhood in two. Depends only
    on the cut's window of ``free`` and ``dt`` (and the cut in its frame): ``memo``, if given, keeps
    the answers by those (a room's split is tried again as its region grows, mostly on the same
    windows)."""
    h, w = free.shape
    mid = (pas.p + pas.q) / 2
    rad = int(np.ceil(reach + pas.width_m / CELL_M / 2))
    r0, r1 = max(int(mid[0]) - rad, 0), min(int(mid[0]) + rad + 1, h)
    c0, c1 = max(int(mid[1]) - rad, 0), min(int(mid[1]) + rad + 1, w)
    off = np.array([r0, c0], np.float64)
    win, dtw = free[r0:r1, c0:c1], dt[r0:r1, c0:c1]
    if memo is None:
        return radii_in(win, dtw, pas, off, reach, thickness)
    digest = hashlib.blake2b(np.ascontiguousarray(win).tobytes(), digest_size=16)
    digest.update(np.ascontiguousarray(dtw).tobytes())
    key = (win.shape, digest.digest(), (pas.p - off).tobytes(), (pas.q - off).tobytes(), pas.width_m,
           reach, thickness)
    if key not in memo:
        if len(memo) >= _MEMO_CAP:
            memo.clear()
        memo[key] = radii_in(win, dtw, pas, off, reach, thickness)
    return memo[key]


_MEMO_CAP = 20_000   # answers kept per memo (one episode's), a few hundred bytes each


def radii_in(win: np.ndarray, dtw: np.ndarray, pas: "Passage", off: np.ndarray, reach: float,
              thickness: int):
    """:func:`local_radii` on the cut's window ``win`` / ``dtw`` whose corner is ``off``."""
    line = np.zeros(win.shape, bool)
    draw_segment(line, pas.p - off, pas.q - off, thickness)
    ring = beside(line.shape, pas.p - off, pas.q - off, thickness)
    lab, _ = ndimage.label(win & ~line, structure=_EIGHT)
    touched = np.unique(lab[ring & (lab > 0)])
    if len(touched) < 2:
        return None
    sizes = np.asarray(ndimage.sum(np.ones_like(lab), lab, touched))
    touched = touched[np.argsort(-sizes)[:2]]
    near = ndimage.binary_dilation(ring & (lab > 0), _EIGHT, iterations=int(reach), mask=lab > 0)
    return [float(dtw[near & (lab == t)].max()) for t in touched]


def narrowness(free: np.ndarray, dt: np.ndarray, pas: "Passage", params: PassageParams,
                memo: dict | None = None) -> float | None:
    """The cut width over each side's inscribed diameter near the cut, summed (clearer where both
    sides widen: a cut beside an opening sees the room too, but on one side only); None where the
    cut fails the ratio tests."""
    width = pas.width_m / CELL_M
    reach = min(params.reach_m / CELL_M, params.reach_factor * width)
    radii = local_radii(free, dt, pas, reach, params.thickness, memo)
    if radii is None:
        return None
    ratio = width / (2 * max(radii))
    if ratio > params.max_ratio or 2 * min(radii) < params.min_side_ratio * width:
        return None
    return ratio + width / (2 * min(radii))


def beside(shape, a: np.ndarray, b: np.ndarray, thickness: int) -> np.ndarray:
    """bool[shape]: the cells beside the segment a-b (within thickness / 2 + 2 cells of it), leaving
    out its end caps: a cut's two sides, not what lies past its ends. Computed on the segment's box
    (every such cell lies in it), the same cells as over the whole array."""
    pad = thickness / 2 + 3
    r0, c0 = (max(int(np.floor(min(a[i], b[i]) - pad)), 0) for i in (0, 1))
    r1, c1 = (min(int(np.ceil(max(a[i], b[i]) + pad)), shape[i]) for i in (0, 1))
    out = np.zeros(shape, bool)
    if r0 >= r1 or c0 >= c1:
        return out
    rr, cc = np.mgrid[r0:r1, c0:c1]
    x = np.stack([rr + 0.5, cc + 0.5], -1) - a
    v = b - a
    t = (x @ v) / max(v @ v, 1e-9)
    d = np.hypot(*np.moveaxis(x - t[..., None] * v, -1, 0))
    out[r0:r1, c0:c1] = (t > 0.05) & (t < 0.95) & (d <= thickness / 2 + 2)
    return out
