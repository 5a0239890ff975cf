"""The embedded world as the batch runner's environment (``explore.types.EnvAdapter``).

The environment ends an agent on STOP; the runner uses STOP only to hold an agent still inside a
rollout, so the done flags are cleared after every step (budgets are the runner's). An agent held
still neither senses nor draws noise (it is stepped as done): how long it waits for the others
changes nothing of its episode. With ``views`` the step also hands back the frames (the runner keeps
each scan's views for the door detector). Episode noise comes from one key per episode
(``sim.env.agent_keys``), so every field of the state moves with its slot when the batch compacts.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from roomseg_jax.kernels.projection import TOP_BAND, explored_map, obstacle_map
from roomseg_jax.sim import env as sim_env
from roomseg_jax.sim.scene import stack_scenes


class SimEnv:
    """``EnvAdapter`` over ``roomseg_jax.sim.env`` with ``params`` (``EnvParams``)."""

    def __init__(self, params: sim_env.EnvParams | None = None, views: bool = True):
        self.params = params or sim_env.EnvParams()
        self.views = views
        cam = self.params.camera
        self.view_shape = (cam.height, cam.width) if views else None
        self.cache_key = ("sim", self.params, views)
        self.batch_invariant = True   # per-agent keys and state: an agent's step ignores its slot

    def select(self, scenes, indices, shape=None):
        return stack_scenes([scenes[i] for i in indices], shape)

    def reset(self, key, scenes, starts):
        return sim_env.reset(self.params, key, scenes, starts)[0]

    def step(self, scenes, state, actions, views=None):
        """``views`` bool[B] (optional): the agents whose rgb is wanted (the rollout: the scanning
        ones); the others' rgb is zeros and their frames skip the surface lookups."""
        state = state.replace(done=actions == int(sim_env.Action.STOP))
        state, obs = sim_env.step(self.params, scenes, state, actions, views=views if self.views else None)
        state = state.replace(done=jnp.zeros_like(state.done))
        return state, (dict(rgb=obs.rgb, depth=obs.depth) if self.views else {})

    def take(self, state, idx):
        """The state of slots ``idx`` (int[B']), PRNG keys included (one per agent)."""
        return jax.tree.map(lambda x: x[idx], state)

    def pose(self, state):
        return state.odom

    def maps(self, state):
        """Free = carved free or holding floor points (< 25 cm), and no obstacle-band point: floor seen
        past low furniture is free although no column carved it; cells with only high points (the
        unseen top of a wardrobe) are not. ``tall``: cells of the wall-only map holding points of
        ``EnvParams.tall_band_m`` (structure that reaches the ceiling: walls, partitions, lintels;
        no furniture)."""
        explored, obstacle = explored_map(state.amap), obstacle_map(state.amap)
        floor = state.amap.seen_free | (state.amap.hits[..., 0] > 0)
        return dict(free=floor & ~obstacle, obstacle=obstacle, explored=explored,
                    wall=obstacle_map(state.wall_map), tall=state.wall_map.hits[..., TOP_BAND] > 0)
