"""The learned baseline as a goal selector of the batch runner (``roomseg run --method learned``).

After every scan the runner asks :meth:`LearnedSelector.select`; the selector builds the policy's
input from the episode's own map exactly as the training rollout does (``policy.features`` on the
obstacle and explored maps, the disks of the earlier decision poses, the robot's cell), runs the
shipped policy (``weights/``, sha256-checked) and returns the chosen block's goal cell as a
FRONTIER goal; the runner drives there with the project's planner (``runner.frontier_goal_steps``
steps, the frontier success radius) and scans, as in training. Like WFD it draws no virtual walls,
so the runner's wavefront covers the whole known map; the episode is DONE when that wavefront finds
no frontier cell (nothing reachable is left to see), else it ends on its step budget or after
``runner.max_idle`` goals without a move.

Actions are sampled (``deterministic=False``, the default: a greedy policy repeats a goal it cannot
reach) with a key fixed per episode (``episode_seed``: the episode id and start), so a run is the
same bit for bit; ``deterministic=True`` takes the argmax.
"""

from __future__ import annotations

import zlib

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.baselines.exploration import free_components
from roomseg_jax.explore.types import Goal, GoalKind, ScanContext
from roomseg_jax.learned import policy as pol
from roomseg_jax.learned import weights_io as wio
from roomseg_jax.learned.rollout import disk_mark

__all__ = ["LearnedSelector", "make_factory", "episode_seed", "decide_one"]

_DECIDE = {}


def decide_one(params, cfg: pol.PolicyConfig, obstacle, explored, visited, rc, key, deterministic: bool):
    """(action int, goal float[2], logits float[A]) for one agent's host maps (bool[H, W]) at ``rc``."""
    fn = _DECIDE.get((cfg, deterministic))
    if fn is None:
        def f(params, obstacle, explored, visited, rc, key):
            obs, origin = pol.features(obstacle, explored, visited, rc, cfg)
            mask = pol.action_mask(obstacle, origin, cfg)
            logits = pol.masked_logits(pol.apply(params, obs[None], cfg)[0][0], mask)
            a = jnp.argmax(logits) if deterministic else jax.random.categorical(key, logits)
            a = a.astype(jnp.int32)
            return a, pol.goal_cell(obstacle, origin, a, cfg), logits
        fn = _DECIDE[(cfg, deterministic)] = jax.jit(f)
    a, goal, logits = fn(params, jnp.asarray(obstacle, bool), jnp.asarray(explored, bool),
                         jnp.asarray(visited, bool), jnp.asarray(rc, jnp.float32), key)
    return int(a), np.asarray(goal, np.float64), np.asarray(logits)


def episode_seed(spec) -> int:
    """A per-episode seed from the episode id and start (same run, same actions)."""
    start = np.round(np.asarray(spec.start, np.float64), 3).tolist()
    return zlib.crc32(f"{int(spec.k)}:{start}".encode())


class LearnedSelector:
    """One episode's learned goal selection (implements ``explore.types.GoalSelector``)."""

    topo = None
    last_kept: list[int] = []

    def __init__(self, start_rc, shape, params: dict, cfg: pol.PolicyConfig, seed: int,
                 visited_radius_cells: float = 3.0, deterministic: bool = False):
        self.params, self.cfg, self.deterministic = params, cfg, deterministic
        self.key = jax.random.PRNGKey(seed)
        self.visited = np.zeros(tuple(shape), bool)
        self.radius = float(visited_radius_cells)
        self.history: list[Goal] = []
        self.actions: list[int] = []

    def walls(self, ctx: ScanContext) -> np.ndarray:
        return np.zeros(ctx.free.shape, bool)

    def select(self, ctx: ScanContext, region, frontier, dist, recompute=None) -> Goal:
        if frontier is not None and not np.asarray(frontier, bool).any():
            goal = Goal(GoalKind.DONE)
        else:
            key = jax.random.fold_in(self.key, len(self.history))
            a, target, _ = decide_one(self.params, self.cfg, ctx.obstacle, ctx.explored, self.visited,
                                      np.asarray(ctx.robot_rc, np.float64), key, self.deterministic)
            self.actions.append(a)
            goal = Goal(GoalKind.FRONTIER, target)
        # the training rollout's disk (rollout.disk_mark), in float64 on the host
        self.visited = disk_mark(self.visited, np.asarray(ctx.robot_rc, np.float64), self.radius, xp=np)
        self.history.append(goal)
        return goal

    def report(self, goal: Goal, reached: bool) -> None:
        """Nothing to learn at run time."""

    def labels(self, maps: dict) -> np.ndarray:
        """int32[H, W]: connected components of the free space it saw (it finds no rooms)."""
        return free_components(maps["free"])


def make_factory(config=None, weights_dir=wio.WEIGHTS_DIR, deterministic: bool = False):
    """``BatchRunner``'s selector factory for the shipped (or ``weights_dir``) policy; loads and
    verifies the weights once."""
    params, manifest = wio.load_weights(weights_dir)
    cfg = pol.PolicyConfig.from_dict(manifest["policy"])
    radius = float(manifest.get("rollout", {}).get("visited_radius_cells", 3.0))
    return lambda spec, shape: LearnedSelector(spec.start[:2], shape, params, cfg, episode_seed(spec),
                                               radius, deterministic)
