"""The training rollout: B parallel episodes, ``rounds`` goal decisions each, in one jitted call.

One decision round (:meth:`World.round`), all on device and batched over B:

1. the agent's maps (``SimEnv.maps``: obstacle, explored) and its odometry pose go through
   ``policy.features`` (vmapped); the policy samples a block of the goal grid (``policy.apply``,
   illegal blocks masked) and ``policy.goal_cell`` turns it into a goal cell;
2. ``navigate.set_goals`` gives every agent its goal with ``goal_steps`` movement steps and the
   frontier success radius, as the batch runner does for a frontier goal (collision marks cleared
   after a goal without a move, as ``runner.clear_collision_marks``);
3. the project's planner rollout (``navigate.make_rollout``: geodesic distance, short-term goal,
   steering, collision recovery, then a 360-degree scan) runs until every agent waits: at most
   ``goal_steps`` moves + ``scan_views`` turns. Each env step is ``sim.env.step`` (move, render
   RGB-D, project depth into the map);
4. reward = newly explored area (m2, explored & explorable cells, ``EnvState.n_explored``) - a step
   cost per action taken - a penalty for a goal that got no move (a wasted decision; the runner ends
   an episode after ``runner.max_idle`` of those in a row), times ``reward_scale``.

:meth:`World.train_rollout` is ``jax.jit`` of a ``lax.scan`` over the rounds: no host round trip per
step or per decision. Only the start of a batch of episodes (``World.start``: reset on the host,
which labels the explorable cells, then the first scan on device) happens between rollouts.

The planner is the full ``make_rollout`` of the batch runner, nested (not a copy), so a trained
policy meets in evaluation the same driver it was trained with. The env is ``SimEnv`` without views
(the rollout stores no frames) and may use a smaller camera for training (``train.py``).
"""

from __future__ import annotations

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.explore import navigate as nv
from roomseg_jax.learned import policy as pol
from roomseg_jax.sim import env as sim_env
from roomseg_jax.sim.adapter import SimEnv
from roomseg_jax.sim.scene import CELL_M

__all__ = ["RolloutConfig", "EpisodeState", "Trajectory", "World", "disk_mark"]


@dataclasses.dataclass(frozen=True)
class RolloutConfig:
    """Static constants of the training rollout (hashable)."""

    rounds: int = 12                 # decisions per training episode
    goal_steps: int = 20             # movement steps per goal (runner.frontier_goal_steps)
    step_cost_m2: float = 0.02       # per action taken (moves, turns and scan turns)
    idle_penalty_m2: float = 0.5     # a goal that got no move
    visited_radius_cells: float = 3.0
    reward_scale: float = 0.2        # reward = scale x (m2 terms)
    deterministic: bool = False      # argmax instead of sampling

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@chex.dataclass
class EpisodeState:
    """B running episodes (leading axis B)."""

    env: sim_env.EnvState    # the world (maps, poses, explored counts)
    nav: nv.NavState         # the planner's per-agent state
    visited: chex.Array      # bool[B, H, W] disks at the poses of earlier decisions


@chex.dataclass
class Trajectory:
    """One training rollout, leading axes [K rounds, B]."""

    obs: chex.Array          # float32[K, B, in, in, C] policy inputs
    mask: chex.Array         # bool[K, B, A] legal actions
    action: chex.Array       # int32[K, B] chosen block
    logp: chex.Array         # float32[K, B] its log-probability under the acting policy
    value: chex.Array        # float32[K, B] value estimate
    reward: chex.Array       # float32[K, B] scaled reward of the round
    gained_m2: chex.Array    # float32[K, B] newly explored area
    steps: chex.Array        # int32[K, B] actions taken in the round
    idle: chex.Array         # bool[K, B] the goal got no move
    coverage: chex.Array     # float32[K, B] coverage ratio after the round
    goal: chex.Array         # float32[K, B, 2] goal cell (row, col)
    env_actions: chex.Array  # int32[K, T, B] the env actions of each round (rows past env_steps: 0)
    env_steps: chex.Array    # int32[K] steps the round's planner loop ran


def disk_mark(mask: chex.Array, rc: chex.Array, radius: float, xp=jnp) -> chex.Array:
    """bool[H, W]: ``mask`` with the cells whose centre is within ``radius`` cells of ``rc`` float[2]
    (row, col) set: the visited disks of the policy's input.

    ``xp``: ``jax.numpy`` in the rollout (float32, traceable) or ``numpy`` for the runner's host
    selector (float64: a cell on the rim may round the other way in float32, and the selector's
    episodes are kept bit for bit)."""
    dtype = xp.float32 if xp is jnp else xp.float64
    rr = xp.arange(mask.shape[0], dtype=dtype)[:, None] + 0.5
    cc = xp.arange(mask.shape[1], dtype=dtype)[None, :] + 0.5
    return mask | ((rr - rc[0]) ** 2 + (cc - rc[1]) ** 2 <= radius * radius)


class World:
    """The embedded world + planner + policy inputs for training (static configuration only)."""

    def __init__(self, env_params: sim_env.EnvParams = sim_env.EnvParams(), nav_params: nv.NavParams = nv.NavParams(),
                 policy_cfg: pol.PolicyConfig = pol.PolicyConfig(), cfg: RolloutConfig = RolloutConfig()):
        self.env_params, self.nav_params, self.policy_cfg, self.cfg = env_params, nav_params, policy_cfg, cfg
        self.adapter = SimEnv(env_params, views=False)
        self.scan_turns = env_params.scan_views
        self.round_steps = cfg.goal_steps + self.scan_turns + 1   # the planner loop's cap per round
        self.planner = nv.make_rollout(self.adapter.step, self.adapter.pose,
                                       lambda st: self.adapter.maps(st)["obstacle"], nav_params, self.round_steps,
                                       forward_cells=env_params.forward_m / CELL_M, scan_turns=self.scan_turns)
        self.train_rollout = jax.jit(self._train_rollout)
        self.decide_jit = jax.jit(self.decide)

    # ------------------------------------------------------------------ episodes
    def start(self, key, scenes, starts) -> EpisodeState:
        """Resets B episodes (``scenes`` stacked [B, ...], ``starts`` float32[B, 3]) and runs their
        first 360-degree scan. The key is consumed."""
        env_state = self.adapter.reset(key, scenes, starts)
        b, shape = env_state.steps.shape[0], env_state.explorable.shape[1:]
        nav = nv.init_nav(b, shape, self.scan_turns)
        env_state, nav, _ = self.planner(env_state, nav, scenes, jnp.int32(b))
        return EpisodeState(env=env_state, nav=nav, visited=jnp.zeros((b,) + tuple(shape), bool))

    # ------------------------------------------------------------------ one decision
    def decide(self, params, ep: EpisodeState, key):
        """Policy step for all B agents: dict of obs, mask, action, logp, value, goal (pure, jittable)."""
        pc = self.policy_cfg
        maps = self.adapter.maps(ep.env)
        rc = self.adapter.pose(ep.env)[:, :2]
        obs, origin = jax.vmap(lambda o, e, v, p: pol.features(o, e, v, p, pc))(
            maps["obstacle"], maps["explored"], ep.visited, rc)
        mask = jax.vmap(lambda o, g: pol.action_mask(o, g, pc))(maps["obstacle"], origin)
        logits, value = pol.apply(params, obs, pc)
        logits = pol.masked_logits(logits, mask)
        if self.cfg.deterministic:
            action = jnp.argmax(logits, axis=-1).astype(jnp.int32)
        else:
            action = jax.random.categorical(key, logits).astype(jnp.int32)
        logp = jnp.take_along_axis(jax.nn.log_softmax(logits), action[:, None], axis=-1)[:, 0]
        goal = jax.vmap(lambda o, g, a: pol.goal_cell(o, g, a, pc))(maps["obstacle"], origin, action)
        return dict(obs=obs, mask=mask, action=action, logp=logp, value=value, goal=goal, rc=rc)

    def orders(self, ep: EpisodeState, d: dict):
        """(visited, nav): the decision pose marked visited; every agent's new goal (``set_goals``)."""
        cfg, b = self.cfg, ep.env.steps.shape[0]
        visited = jax.vmap(lambda v, p: disk_mark(v, p, cfg.visited_radius_cells))(ep.visited, d["rc"])
        clear = ~ep.nav.reached & (ep.nav.goal_moves == 0)
        nav = nv.set_goals(ep.nav, jnp.ones((b,), bool), d["goal"], jnp.full((b,), cfg.goal_steps, jnp.int32),
                           jnp.full((b,), self.nav_params.success_radius_cells, jnp.float32),
                           jnp.zeros((b,), bool), clear=clear)
        return visited, nav

    def outcome(self, before: chex.Array, env_state, nav) -> dict:
        """Reward terms of a round: ``before`` int32[B] explored cells when it started."""
        cfg = self.cfg
        gained = (env_state.n_explored - before).astype(jnp.float32) * (CELL_M * CELL_M)
        idle = nav.goal_moves == 0
        steps = nav.moves
        reward = cfg.reward_scale * (gained - cfg.step_cost_m2 * steps - cfg.idle_penalty_m2 * idle)
        cov = env_state.n_explored / jnp.maximum(env_state.n_explorable, 1)
        return dict(reward=reward, gained_m2=gained, steps=steps, idle=idle, coverage=cov)

    def round(self, params, ep: EpisodeState, scenes, key):
        """One decision round (module docstring): (episode state, per-round record)."""
        d = self.decide(params, ep, key)
        visited, nav = self.orders(ep, d)
        env_state, nav, trace = self.planner(ep.env, nav, scenes, jnp.int32(ep.env.steps.shape[0]))
        rec = dict(obs=d["obs"], mask=d["mask"], action=d["action"], logp=d["logp"], value=d["value"],
                   goal=d["goal"], env_actions=trace["actions"], env_steps=trace["n_steps"],
                   **self.outcome(ep.env.n_explored, env_state, nav))
        return EpisodeState(env=env_state, nav=nav, visited=visited), rec

    # ------------------------------------------------------------------ the whole rollout
    def round_keys(self, key) -> chex.Array:
        """The per-round keys a rollout with ``key`` uses (the host reference loop uses the same)."""
        return jax.random.split(key, self.cfg.rounds)

    def _train_rollout(self, params, ep: EpisodeState, scenes, key):
        """(final EpisodeState, Trajectory [K, B]) over ``cfg.rounds`` decisions. The key is consumed."""
        def body(ep, k):
            return self.round(params, ep, scenes, k)

        ep, rec = jax.lax.scan(body, ep, self.round_keys(key))
        traj = Trajectory(**rec)
        chex.assert_shape(traj.action, (self.cfg.rounds, ep.env.steps.shape[0]))
        return ep, traj


def episode_steps(traj: Trajectory) -> np.ndarray:
    """int[B]: actions taken over the rollout, per episode (host)."""
    return np.asarray(traj.steps).sum(0)
