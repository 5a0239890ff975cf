"""PPO (Schulman et al. 2017) on the goal policy, written with optax.

Per training rollout (``rollout.Trajectory``, [K rounds, B episodes]): generalised advantage
estimation (:func:`gae`; each episode ends after its K rounds, so the value after the last round is
0), then ``epochs`` passes over the K x B decisions in ``minibatches`` shuffled minibatches, each one
optax step on the loss (:func:`loss_fn`)::

    loss = -E[min(r A, clip(r, 1-eps, 1+eps) A)] + vf_coef E[(V - R)^2] - ent_coef E[H(pi)]

with r = pi(a|s) / pi_old(a|s) over the legal actions only (masked logits), A the advantages
normalised over the rollout, R = A_gae + V_old the returns. Gradients are clipped by global norm.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import chex
import jax
import jax.numpy as jnp
import optax

from roomseg_jax.learned import policy as pol

__all__ = ["PPOConfig", "TrainState", "make_optimizer", "init_state", "gae", "loss_fn", "update", "flatten"]


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Static PPO constants (hashable)."""

    lr: float = 3e-4
    gamma: float = 0.95        # per decision (a decision is <= 32 env steps)
    lam: float = 0.9
    clip: float = 0.2
    vf_coef: float = 0.5
    ent_coef: float = 0.01
    epochs: int = 4
    minibatches: int = 4
    max_grad_norm: float = 0.5

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@chex.dataclass
class TrainState:
    params: dict             # policy parameter pytree (``policy.init_params``)
    opt_state: tuple         # optax state of ``make_optimizer``
    step: chex.Array         # int32[] PPO updates done (one per rollout)


def make_optimizer(cfg: PPOConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.lr))


def init_state(params: dict, cfg: PPOConfig) -> TrainState:
    return TrainState(params=params, opt_state=make_optimizer(cfg).init(params), step=jnp.int32(0))


def gae(reward: chex.Array, value: chex.Array, gamma: float, lam: float):
    """(advantages, returns) float32[K, B] for episodes that end after round K (next value 0)."""
    chex.assert_equal_shape([reward, value])
    next_value = jnp.concatenate([value[1:], jnp.zeros_like(value[:1])], axis=0)
    delta = reward + gamma * next_value - value

    def back(carry, d):
        a = d + gamma * lam * carry
        return a, a

    _, adv = jax.lax.scan(back, jnp.zeros_like(value[0]), delta, reverse=True)
    return adv, adv + value


def flatten(traj, adv, ret) -> dict:
    """The K x B decisions as one batch of N = K x B samples."""
    n = traj.action.shape[0] * traj.action.shape[1]
    fl = lambda x: x.reshape((n,) + x.shape[2:])  # noqa: E731
    return dict(obs=fl(traj.obs), mask=fl(traj.mask), action=fl(traj.action), logp=fl(traj.logp),
                value=fl(traj.value), adv=fl(adv), ret=fl(ret))


def loss_fn(params: dict, batch: dict, policy_cfg: pol.PolicyConfig, cfg: PPOConfig):
    """(loss, metrics) of one minibatch (``flatten``'s keys; ``adv`` already normalised)."""
    logits, value = pol.apply(params, batch["obs"], policy_cfg)
    logits = pol.masked_logits(logits, batch["mask"])
    logp_all = jax.nn.log_softmax(logits)
    logp = jnp.take_along_axis(logp_all, batch["action"][:, None], axis=-1)[:, 0]
    ratio = jnp.exp(logp - batch["logp"])
    adv = batch["adv"]
    pg = -jnp.mean(jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg.clip, 1 + cfg.clip) * adv))
    vf = jnp.mean((value - batch["ret"]) ** 2)
    probs = jnp.exp(logp_all)
    ent = -jnp.mean(jnp.sum(jnp.where(batch["mask"], probs * logp_all, 0.0), axis=-1))
    loss = pg + cfg.vf_coef * vf - cfg.ent_coef * ent
    approx_kl = jnp.mean(batch["logp"] - logp)
    return loss, dict(loss=loss, pg=pg, vf=vf, entropy=ent, approx_kl=approx_kl,
                      clip_frac=jnp.mean(jnp.abs(ratio - 1) > cfg.clip))


@partial(jax.jit, static_argnames=("policy_cfg", "cfg"))
def update(state: TrainState, traj, key, policy_cfg: pol.PolicyConfig, cfg: PPOConfig):
    """One PPO update from a rollout: (new TrainState, mean metrics over the minibatch steps).
    The key is consumed (minibatch shuffles)."""
    adv, ret = gae(traj.reward, traj.value, cfg.gamma, cfg.lam)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    data = flatten(traj, adv, ret)
    n = data["action"].shape[0]
    mb = n // cfg.minibatches
    opt = make_optimizer(cfg)
    grad_fn = jax.grad(loss_fn, has_aux=True)

    def epoch(carry, k):
        params, opt_state = carry
        perm = jax.random.permutation(k, n)[: mb * cfg.minibatches].reshape(cfg.minibatches, mb)

        def step(carry, idx):
            params, opt_state = carry
            batch = jax.tree.map(lambda x: x[idx], data)
            grads, metrics = grad_fn(params, batch, policy_cfg, cfg)
            updates, opt_state = opt.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), metrics

        return jax.lax.scan(step, (params, opt_state), perm)

    (params, opt_state), metrics = jax.lax.scan(epoch, (state.params, state.opt_state),
                                                jax.random.split(key, cfg.epochs))
    metrics = jax.tree.map(jnp.mean, metrics)
    return TrainState(params=params, opt_state=opt_state, step=state.step + 1), metrics
