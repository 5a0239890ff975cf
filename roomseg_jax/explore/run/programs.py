"""The runner's compiled programs (the jitted navigation rollout and map read-out), one compile per
environment and planner setup, shared by every runner of the process."""

from __future__ import annotations

import jax

from roomseg_jax.explore import navigate as nv
from roomseg_jax.explore.run import sharding

_COMPILED: dict = {}   # (env key, planner setup, devices) -> (jitted rollout, jitted maps)


def rollout_programs(env, config, kernels: dict, ndev: int, sharded: bool):
    """(rollout, maps) for ``env`` (``types.EnvAdapter``) and ``config`` (``roomseg_jax.config.Config``):
    ``navigate.make_rollout`` with the kernel overrides ``kernels`` ({"distance", "stg", "steer"}),
    over ``ndev`` devices (``sharded``: the rollout's loop condition counts the whole mesh)."""
    key = (env.cache_key, config.nav, config.forward_cells, config.scan_views, config.runner.rollout_cap,
           tuple(sorted(kernels.items())), ndev)
    if key not in _COMPILED:
        rollout = nv.make_rollout(lambda sc, st, a, *views: env.step(sc, st, a, *views), env.pose,
                                  lambda st: env.maps(st)["obstacle"], config.nav, config.runner.rollout_cap,
                                  forward_cells=config.forward_cells, distance_fn=kernels.get("distance"),
                                  stg_fn=kernels.get("stg"), steer_fn=kernels.get("steer"),
                                  scan_turns=config.scan_views, view_shape=env.view_shape,
                                  axis_name=sharding.AXIS if sharded else None, donate=True)
        _COMPILED[key] = (rollout, jax.jit(env.maps))
    return _COMPILED[key]
