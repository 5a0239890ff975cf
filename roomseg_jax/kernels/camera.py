"""Pinhole camera shared by the renderer and the depth projection.

Pixel ``(i, j)`` (row, column of the image) looks along the camera-frame direction
``(forward, right, up) = (1, x_j, y_i)`` with ``x_j = (j + 0.5 - W/2) / f`` and
``y_i = (H/2 - i - 0.5) / f``, ``f = (W/2) / tan(hfov/2)`` (Active Neural SLAM's convention).
Depth is planar z-depth in metres along ``forward``.  In the map, ``forward`` is the heading
direction ``(sin a, cos a)`` in ``(row, col)`` and ``right`` is ``(cos a, -sin a)``, so image column
``j`` sees the world direction ``a + atan(x_j)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def _key(default, doc: str, **allowed):
    """A configuration key (``roomseg_jax.config.key.key``'s metadata, written here by hand: kernels
    import nothing outside kernels/); ``env.camera`` of the tree, checked by ``EnvParams``."""
    return dataclasses.field(default=default, metadata=dict(doc=doc, **allowed))


@dataclasses.dataclass(frozen=True)
class CameraIntrinsics:
    """Static camera parameters (hashable: pass as a static argument to jitted functions)."""

    width: int = _key(128, "image width (pixels)", lo=1, hi=4096)
    height: int = _key(128, "image height (pixels)", lo=1, hi=4096)
    hfov_deg: float = _key(90.0, "horizontal field of view (degrees)", lo=0.0, hi=180.0, lo_open=True, hi_open=True)
    height_m: float = _key(1.25, "camera height above the floor (m)", lo=0.0, hi=10.0, lo_open=True)
    max_depth_m: float = _key(10.0, "depth is clipped to this (m)", lo=0.0, hi=1000.0, lo_open=True)

    @property
    def focal_px(self) -> float:
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    def column_tangents(self) -> np.ndarray:
        """float32[W]: ``x_j``, the rightward tangent of each image column."""
        return ((np.arange(self.width) + 0.5 - self.width / 2.0) / self.focal_px).astype(np.float32)

    def row_tangents(self) -> np.ndarray:
        """float32[H]: ``y_i``, the upward tangent of each image row (positive above the horizon)."""
        return ((self.height / 2.0 - np.arange(self.height) - 0.5) / self.focal_px).astype(np.float32)
