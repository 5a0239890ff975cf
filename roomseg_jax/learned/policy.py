"""The ANS-style global policy: map channels -> a distribution over a coarse goal grid, plus a value.

Input (one agent, :func:`features`): a ``win x win`` window of the agent's map (cells), centred on
the agent and clamped to the map (the whole map when it is smaller: it is padded), max / mean-pooled
by ``pool`` to ``in_size x in_size`` pixels, channels ``CHANNELS``:

- ``obstacle``  max over the pool: any obstacle cell (25-150 cm band) in the pixel;
- ``explored``  mean over the pool: the fraction of the pixel's cells observed;
- ``visited``   max over the pool: the agent stood there at an earlier decision (a disk);
- ``agent``     one-hot: the agent's pixel.

Output: logits float32[A] over the ``grid x grid`` blocks of the window (A = grid^2; a block is
``win / grid`` cells, 0.8 m at the defaults) and a value float32[]. A block is a legal action when it
holds a cell inside the map that is not a known obstacle (:func:`action_mask`); the goal of a block is
its cell nearest the block's centre that is inside the map and not a known obstacle
(:func:`goal_cell`). The network (:func:`apply`): four 3x3 convolutions (two of stride 2, ReLU) to
``grid x grid`` features; the policy head is a 1x1 convolution over those features and a projected
global mean, the value head a dense layer over the global mean and max.

Parameters are a plain dict pytree of float32 arrays (no flax here); :func:`init_params` makes them.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial

import chex
import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["PolicyConfig", "CHANNELS", "init_params", "apply", "features", "action_mask", "goal_cell",
           "masked_logits", "param_shapes", "n_params"]

CHANNELS = ("obstacle", "explored", "visited", "agent")


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """Static sizes of the policy (hashable; they set array shapes)."""

    win: int = 256                          # window side, map cells (12.8 m at 5 cm)
    pool: int = 4                           # map cells per input pixel
    grid: int = 16                          # goal grid side: A = grid^2 actions
    widths: tuple[int, ...] = (16, 32, 32, 32)   # conv channels (strides 2, 2, 1, 1)
    hidden: int = 64                        # value head width

    def __post_init__(self):
        if self.win % self.pool or (self.win // self.pool) % self.grid:
            raise ValueError(f"win {self.win} must be a multiple of pool {self.pool} x grid {self.grid}")
        if (self.win // self.pool) != 4 * self.grid:
            raise ValueError("the two stride-2 convolutions need in_size == 4 x grid "
                             f"(in_size {self.win // self.pool}, grid {self.grid})")
        if len(self.widths) != 4:
            raise ValueError(f"widths must have 4 entries, got {self.widths}")

    @property
    def in_size(self) -> int:
        return self.win // self.pool

    @property
    def block(self) -> int:
        """Map cells per goal block side."""
        return self.win // self.grid

    @property
    def n_actions(self) -> int:
        return self.grid * self.grid

    def to_dict(self) -> dict:
        return dict(win=self.win, pool=self.pool, grid=self.grid, widths=list(self.widths), hidden=self.hidden)

    @classmethod
    def from_dict(cls, d: dict) -> "PolicyConfig":
        return cls(win=int(d["win"]), pool=int(d["pool"]), grid=int(d["grid"]),
                   widths=tuple(int(w) for w in d["widths"]), hidden=int(d["hidden"]))


# ------------------------------------------------------------------ parameters
def param_shapes(cfg: PolicyConfig) -> dict:
    """{layer: {name: shape}} of the parameter pytree (conv kernels HWIO)."""
    c = len(CHANNELS)
    w1, w2, w3, w4 = cfg.widths
    return {"conv1": {"w": (3, 3, c, w1), "b": (w1,)}, "conv2": {"w": (3, 3, w1, w2), "b": (w2,)},
            "conv3": {"w": (3, 3, w2, w3), "b": (w3,)}, "conv4": {"w": (3, 3, w3, w4), "b": (w4,)},
            "glob": {"w": (w4, w4), "b": (w4,)}, "pi": {"w": (2 * w4, 1), "b": (1,)},
            "v1": {"w": (2 * w4, cfg.hidden), "b": (cfg.hidden,)}, "v2": {"w": (cfg.hidden, 1), "b": (1,)}}


def n_params(params) -> int:
    return int(sum(np.prod(x.shape) for x in jax.tree.leaves(params)))


def init_params(key, cfg: PolicyConfig = PolicyConfig()) -> dict:
    """He-normal weights, zero biases; the policy head scaled by 0.01 (near-uniform first policy).
    The key is consumed. One compiled program (eager, each weight shape would compile its own draw)."""
    return _init_jit(key, cfg)


@partial(jax.jit, static_argnums=1)
def _init_jit(key, cfg: PolicyConfig) -> dict:
    shapes = param_shapes(cfg)
    keys = dict(zip(sorted(shapes), jax.random.split(key, len(shapes))))
    out = {}
    for name, s in shapes.items():
        fan_in = int(np.prod(s["w"][:-1]))
        scale = math.sqrt(2.0 / fan_in) * (0.01 if name == "pi" else 1.0)
        out[name] = {"w": scale * jax.random.normal(keys[name], s["w"], jnp.float32),
                     "b": jnp.zeros(s["b"], jnp.float32)}
    return out


# ------------------------------------------------------------------ network
def _conv(x, layer, stride: int):
    y = jax.lax.conv_general_dilated(x, layer["w"], (stride, stride), "SAME",
                                     dimension_numbers=("NHWC", "HWIO", "NHWC"))
    return jax.nn.relu(y + layer["b"])


def apply(params: dict, obs: chex.Array, cfg: PolicyConfig = PolicyConfig()):
    """obs float32[N, in, in, C] -> (logits float32[N, A], value float32[N]); A = grid^2, row-major."""
    chex.assert_rank(obs, 4)
    chex.assert_axis_dimension(obs, 1, cfg.in_size)
    chex.assert_axis_dimension(obs, 3, len(CHANNELS))
    x = _conv(obs, params["conv1"], 2)
    x = _conv(x, params["conv2"], 2)
    x = _conv(x, params["conv3"], 1)
    x = _conv(x, params["conv4"], 1)                     # [N, grid, grid, w4]
    g = jnp.mean(x, axis=(1, 2))                         # [N, w4]
    gp = jax.nn.relu(g @ params["glob"]["w"] + params["glob"]["b"])
    both = jnp.concatenate([x, jnp.broadcast_to(gp[:, None, None, :], x.shape)], axis=-1)
    logits = (both @ params["pi"]["w"] + params["pi"]["b"])[..., 0].reshape(obs.shape[0], -1)
    h = jax.nn.relu(jnp.concatenate([g, jnp.max(x, axis=(1, 2))], -1) @ params["v1"]["w"] + params["v1"]["b"])
    value = (h @ params["v2"]["w"] + params["v2"]["b"])[:, 0]
    chex.assert_shape(logits, (obs.shape[0], cfg.n_actions))
    return logits, value


def masked_logits(logits: chex.Array, mask: chex.Array) -> chex.Array:
    """Illegal actions get -1e9 (finite: no NaN in softmax / entropy); an all-illegal row stays as is."""
    any_ok = jnp.any(mask, axis=-1, keepdims=True)
    return jnp.where(mask | ~any_ok, logits, -1e9)


# ------------------------------------------------------------------ inputs and goals (one agent)
def window_origin(shape: tuple[int, int], rc: chex.Array, cfg: PolicyConfig) -> chex.Array:
    """int32[2]: top-left cell of the window around ``rc`` float[2] (clamped; 0 where the map is smaller)."""
    lim = jnp.array([max(shape[0] - cfg.win, 0), max(shape[1] - cfg.win, 0)], jnp.int32)
    return jnp.clip(jnp.floor(rc).astype(jnp.int32) - cfg.win // 2, 0, lim)


def _cut(x: chex.Array, origin, cfg: PolicyConfig, fill) -> chex.Array:
    """[win, win] window of the map ``x`` [H, W] at ``origin`` (padded with ``fill`` past the map)."""
    H, W = x.shape
    pad = ((0, max(cfg.win - H, 0)), (0, max(cfg.win - W, 0)))
    return jax.lax.dynamic_slice(jnp.pad(x, pad, constant_values=fill), (origin[0], origin[1]), (cfg.win, cfg.win))


def _pool(x: chex.Array, size: int, how: str) -> chex.Array:
    n = x.shape[0] // size
    y = x.reshape(n, size, n, size).astype(jnp.float32)
    return y.max(axis=(1, 3)) if how == "max" else y.mean(axis=(1, 3))


def features(obstacle: chex.Array, explored: chex.Array, visited: chex.Array, rc: chex.Array,
             cfg: PolicyConfig = PolicyConfig()):
    """(obs float32[in, in, C], origin int32[2]) of one agent: maps bool[H, W], ``rc`` float[2] cells."""
    chex.assert_equal_shape([obstacle, explored, visited])
    chex.assert_shape(rc, (2,))
    origin = window_origin(obstacle.shape, rc, cfg)
    chans = [_pool(_cut(obstacle, origin, cfg, False), cfg.pool, "max"),
             _pool(_cut(explored, origin, cfg, False), cfg.pool, "mean"),
             _pool(_cut(visited, origin, cfg, False), cfg.pool, "max")]
    pix = jnp.clip(((jnp.floor(rc).astype(jnp.int32) - origin) // cfg.pool), 0, cfg.in_size - 1)
    chans.append(jnp.zeros((cfg.in_size, cfg.in_size), jnp.float32).at[pix[0], pix[1]].set(1.0))
    return jnp.stack(chans, axis=-1), origin


def _usable(obstacle: chex.Array, origin, cfg: PolicyConfig) -> chex.Array:
    """bool[win, win]: window cells inside the map and not a known obstacle."""
    inside = _cut(jnp.ones(obstacle.shape, bool), origin, cfg, False)
    return inside & ~_cut(obstacle, origin, cfg, True)


def action_mask(obstacle: chex.Array, origin, cfg: PolicyConfig = PolicyConfig()) -> chex.Array:
    """bool[A]: blocks holding at least one usable cell."""
    u = _usable(obstacle, origin, cfg).reshape(cfg.grid, cfg.block, cfg.grid, cfg.block)
    return u.any(axis=(1, 3)).reshape(-1)


def goal_cell(obstacle: chex.Array, origin, action, cfg: PolicyConfig = PolicyConfig()) -> chex.Array:
    """float32[2] (row, col) map-cell centre of block ``action`` (int32[]): its usable cell nearest the
    block centre (the centre itself when the block has none)."""
    u = _usable(obstacle, origin, cfg)
    br, bc = action // cfg.grid, action % cfg.grid
    blk = jax.lax.dynamic_slice(u, (br * cfg.block, bc * cfg.block), (cfg.block, cfg.block))
    off = jnp.arange(cfg.block, dtype=jnp.float32) + 0.5 - cfg.block / 2
    d2 = off[:, None] ** 2 + off[None, :] ** 2
    best = jnp.argmin(jnp.where(blk, d2, d2 + 1e6))
    cell = jnp.stack([br * cfg.block + best // cfg.block, bc * cfg.block + best % cfg.block]) + origin
    return cell.astype(jnp.float32) + 0.5
