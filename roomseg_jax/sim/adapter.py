"""The embedded world as the batch runner's environment (``explore.types.EnvAdapter``).

The environment ends an agent on STOP; the runner uses STOP only to hold an agent still inside a
rollout, so the done flags are cleared before every step (budgets are the runner's). With ``views``
the step also hands back the frames (the runner keeps each scan's views for the door detector).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from roomseg_jax.kernels.projection import explored_map, obstacle_map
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
        # the noise draws split one key over the batch positions: compaction would change them
        p = self.params
        self.batch_invariant = max(p.motion_noise_m, p.turn_noise_deg, p.depth_noise) == 0

    def select(self, scenes, indices):
        return stack_scenes([scenes[i] for i in indices])

    def reset(self, key, scenes, starts):
        return sim_env.reset(self.params, key, scenes, starts)[0]

    def step(self, scenes, state, actions):
        state = state.replace(done=jnp.zeros_like(state.done))
        state, obs = sim_env.step(self.params, scenes, state, actions)
        return state, (dict(rgb=obs.rgb, depth=obs.depth) if self.views else {})

    def take(self, state, idx):
        """The state of slots ``idx`` (int[B']): every field but the batch's one PRNG key."""
        return jax.tree.map(lambda x: x[idx], state.replace(key=None)).replace(key=state.key)

    def pose(self, state):
        return state.odom

    def maps(self, state):
        """Free = carved free or holding floor points (< 25 cm), and no obstacle-band point: floor seen
        past low furniture is free although no column carved it; cells with only high points (the
        unseen top of a wardrobe) are not."""
        explored, obstacle = explored_map(state.amap), obstacle_map(state.amap)
        floor = state.amap.seen_free | (state.amap.hits[..., 0] > 0)
        return dict(free=floor & ~obstacle, obstacle=obstacle, explored=explored,
                    wall=obstacle_map(state.wall_map))
