"""Host-side morphology on grid maps: the cells scipy.ndimage gives, computed with OpenCV.

The runner dilates and min-filters whole maps on the host after every scan (the wavefront's
obstacle inflation, a room's rim, the rim's distances), where scipy's cost on a building-sized map
showed in the profile (docs/DECISIONS.md 8.8); each function here equals its scipy counterpart cell
for cell (``tests/test_morphology.py``). Beside them the one way a segment (a door, a passage) is
drawn into a grid (:func:`draw_segment`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def dilate_square(mask: np.ndarray, radius: int = 1) -> np.ndarray:
    """bool[H, W]: ``mask`` (bool[H, W]) grown by ``radius`` cells in all 8 directions, i.e. by a
    (2 radius + 1)-cell square; outside the grid counts as False. Equals
    ``ndimage.binary_dilation(mask, np.ones((3, 3)), iterations=radius)``."""
    mask = np.ascontiguousarray(mask, bool)
    if radius <= 0:
        return mask.copy()
    if mask.ndim != 2:
        raise ValueError(f"dilate_square: mask must be 2-D [H, W], got shape {mask.shape}")
    size = 2 * int(radius) + 1
    return cv2.dilate(mask.view(np.uint8), np.ones((size, size), np.uint8)).view(bool)


def min_filter3(values: np.ndarray) -> np.ndarray:
    """float[H, W]: the minimum over each cell's 3 x 3 neighbourhood of ``values`` (float32 or
    float64, ``inf`` allowed), outside the grid ``+inf``. Equals
    ``ndimage.minimum_filter(values, size=3, mode="constant", cval=np.inf)``."""
    values = np.ascontiguousarray(values)
    if values.ndim != 2 or values.dtype not in (np.float32, np.float64):
        raise ValueError(f"min_filter3: values must be float32 / float64 [H, W], got {values.dtype}{list(values.shape)}")
    return cv2.erode(values, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)


def cells(mask: np.ndarray) -> np.ndarray:
    """int64[N, 2]: the (row, col) of every True cell of ``mask`` bool[H, W], in row-major order.
    Equals ``np.argwhere(mask)``, from the flat indices: ``np.argwhere`` builds both coordinate arrays
    of a 2-D ``nonzero``, slow on a building-sized map (figures: docs/DECISIONS.md 8.20)."""
    if np.ndim(mask) != 2:
        raise ValueError(f"cells: mask must be 2-D [H, W], got shape {np.shape(mask)}")
    flat = np.flatnonzero(mask)
    out = np.empty((len(flat), 2), np.int64)
    out[:, 0], out[:, 1] = np.divmod(flat, np.shape(mask)[1])
    return out


def box(mask: np.ndarray, margin: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """((r0, r1), (c0, c1)): the bounding box of the cells of ``mask`` bool[H, W] (at least one) grown by
    ``margin`` cells, inside the map: slices ``[r0:r1, c0:c1]``."""
    h, w = mask.shape
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    return ((max(int(rows[0]) - margin, 0), min(int(rows[-1]) + 1 + margin, h)),
            (max(int(cols[0]) - margin, 0), min(int(cols[-1]) + 1 + margin, w)))


def window_ladder(window: int, h: int, w: int, levels: int) -> list[tuple[int, int]]:
    """Window sizes (rows, cols) ``window`` x 1, 2, 4, ... (``levels`` of them), each smaller than the
    (h, w) map (none for ``window`` <= 0): few shapes, so few compiled programs."""
    sizes = []
    for k in range(levels if window > 0 else 0):
        size = (min(window << k, h), min(window << k, w))
        if size == (h, w):
            break
        sizes.append(size)
    return sizes


def draw_segment(mask: np.ndarray, a: np.ndarray, b: np.ndarray, thickness: int,
                 origin: tuple[int, int] = (0, 0)) -> None:
    """Marks the cells within ``thickness / 2`` of the segment a-b (cells) in ``mask`` bool[H, W], in
    place; ``mask`` may be a window whose first cell is the map's cell ``origin`` (the same cells as
    drawn on the whole map, where they fall in the window)."""
    h, w = mask.shape
    n = int(math.ceil(np.abs(b - a).max() * 2)) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = a[None] * (1 - t) + b[None] * t
    half = (thickness - 1) // 2
    off = np.arange(-half, half + 1)
    # every (point, row offset, column offset) at once: the cells of the square brush at each point
    rr = np.broadcast_to(np.floor(pts[:, 0]).astype(int)[:, None, None] + (off - origin[0])[None, :, None],
                         (n, len(off), len(off)))
    cc = np.broadcast_to(np.floor(pts[:, 1]).astype(int)[:, None, None] + (off - origin[1])[None, None, :],
                         (n, len(off), len(off)))
    ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    mask[rr[ok], cc[ok]] = True
