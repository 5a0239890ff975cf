"""The embedded episode suites: the demo's procedural apartments (``roomseg demo``), which the runner
and GPU benchmarks and the batch-invariance experiment also run. Above explore/ and sim/ (it builds
scenes and episode specs), below the command line, the benchmarks and the experiments; importing it
loads no jax (the builder imports the world when called)."""

from __future__ import annotations

DEMO_SEEDS = (11, 12, 13, 14, 15)   # scene seeds of ``roomseg demo`` (procedural:apartment:seed=N:clutter=0.3)
DEMO_STARTS = 4


def apartment_suite(n_scenes: int, n_starts: int, seed0: int = 0):
    """(scenes, infos, specs): procedural cluttered apartments (``DEMO_SEEDS``, then 100, 101, ...,
    each + ``seed0``) with seeded starts; episode k = scene * n_starts + j."""
    import numpy as np

    from roomseg_jax.explore.run.scenes import scene_info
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


__all__ = ["DEMO_SEEDS", "DEMO_STARTS", "apartment_suite"]
