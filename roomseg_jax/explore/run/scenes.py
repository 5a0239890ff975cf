"""The runner's host record of a scene (``types.SceneInfo``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from roomseg_jax.explore.types import SceneInfo


def scene_info(scene, gt: np.ndarray | None, name: str, fill: str) -> SceneInfo:
    """``SceneInfo`` of one (unpadded) Scene; ``gt`` int32 in the scene's frame or None (no scores);
    ``fill``: "rooms" where the ground truth counts furniture as room (ipa maps), else "free"."""
    from roomseg_jax.explore.doors.sources import gt_separators
    from roomseg_jax.explore.types import MapFrame, SceneInfo
    from roomseg_jax.sim.scene import CELL_M, passable
    h, w = scene.shape
    origin = tuple(float(x) for x in np.asarray(scene.origin_m))
    return SceneInfo(passable=np.asarray(passable(scene)), gt=gt, doors=gt_separators(np.asarray(scene.room)),
                     frame=MapFrame(h, w, CELL_M, origin), crop=(h, w), name=name, fill=fill)
