"""The runner's host record of a scene (``types.SceneInfo``), and the embedded apartment suite of ``roomseg demo``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from roomseg_jax.explore.types import SceneInfo

# the modules below (jax among them) are imported where they are used: ``roomseg demo`` reads the
# constants while it checks its arguments, before jax loads (issue 18)
DEMO_SEEDS = (11, 12, 13, 14, 15)   # scene seeds of ``roomseg demo`` (procedural:apartment:seed=N:clutter=0.3)
DEMO_STARTS = 4


def scene_info(scene, gt: np.ndarray | None, name: str, fill: str) -> SceneInfo:
    """``SceneInfo`` of one (unpadded) Scene; ``gt`` int32 in the scene's frame or None (no scores);
    ``fill``: "rooms" where the ground truth counts furniture as room (ipa maps), else "free"."""
    from roomseg_jax.explore.door_sources import gt_separators
    from roomseg_jax.explore.types import MapFrame, SceneInfo
    from roomseg_jax.sim.scene import CELL_M, passable
    h, w = scene.shape
    origin = tuple(float(x) for x in np.asarray(scene.origin_m))
    return SceneInfo(passable=np.asarray(passable(scene)), gt=gt, doors=gt_separators(np.asarray(scene.room)),
                     frame=MapFrame(h, w, CELL_M, origin), crop=(h, w), name=name, fill=fill)


def apartment_suite(n_scenes: int, n_starts: int, seed0: int = 0):
    """(scenes, infos, specs): procedural cluttered apartments (``DEMO_SEEDS``, then 100, 101, ...,
    each + ``seed0``) with seeded starts; episode k = scene * n_starts + j."""
    from roomseg_jax.explore.types import EpisodeSpec
    from roomseg_jax.sim.maps_io import scene_from_spec
    from roomseg_jax.sim.starts import sample_starts
    scenes, infos, specs = [], [], []
    seeds = list(DEMO_SEEDS) + [100 + i for i in range(max(0, n_scenes - len(DEMO_SEEDS)))]
    for i, s in enumerate(seeds[:n_scenes]):
        spec = f"procedural:apartment:seed={s + seed0}:clutter=0.3"
        scene = scene_from_spec(spec)
        info = scene_info(scene, np.asarray(scene.room, np.int32), spec, "free")
        scenes.append(scene)
        infos.append(info)
        for st in sample_starts(info.passable, n_starts, seed=1000 * (s + seed0) + 7):
            specs.append(EpisodeSpec(k=len(specs), scene=i, start=st))
    return scenes, infos, specs
