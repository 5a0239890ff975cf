"""Connected-component labelling of a boolean grid (4- or 8-connectivity).

``label_components(mask bool[H,W], connectivity=8) -> int32[H,W]``: 0 on background; every
component gets the id ``1 + (smallest flat index r * W + c of its cells)``. Ids are therefore
deterministic (independent of the algorithm's order) but *not consecutive*; use
:func:`relabel_consecutive` on the host for ids ``1..N``.

Method: min-label propagation. Each cell starts with its own id; rounds spread the minimum along
row runs (a forward and a backward ``lax.scan`` over the columns) and then down and up the rows
(``lax.scan`` over rows; a row takes the minimum of its 4- or 8-neighbours in the row before),
until nothing changes (``lax.while_loop``). As in the wavefront, a round follows whole runs, so
the number of rounds grows with the turns of the paths from each component's first cell, not with
the component's size. Sequential scans, not associative ones: faster on XLA:CPU (a sequential scan over 480
rows took ~0.15 ms against ~4 ms associative; docs/DECISIONS.md 2.3).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def _run_min(labels, mask, big, reverse: bool):
    """Scan along axis 0: each masked cell takes the min over the masked run before it."""
    def step(carry, lm):
        lab, m = lm
        cur = jnp.where(m, jnp.minimum(lab, carry), big)
        return cur, cur

    _, out = jax.lax.scan(step, jnp.full_like(labels[0], big), (labels, mask), reverse=reverse)
    return out


def _neighbour_min(row, big, connectivity: int):
    """The min over the (4: same column; 8: also the two diagonal) cells of the row before."""
    if connectivity == 4:
        return row
    pad = jnp.full_like(row[:1], big)
    left = jnp.concatenate([pad, row[:-1]])
    right = jnp.concatenate([row[1:], pad])
    return jnp.minimum(row, jnp.minimum(left, right))


def _sweep(labels, mask, big, connectivity: int, reverse: bool):
    """Scan over rows: a masked cell takes the min of itself and its neighbours in the row before."""
    def step(prev, lm):
        lab, m = lm
        cur = jnp.where(m, jnp.minimum(lab, _neighbour_min(prev, big, connectivity)), big)
        return cur, cur

    _, out = jax.lax.scan(step, jnp.full_like(labels[0], big), (labels, mask), reverse=reverse)
    return out


def _round(labels, mask, big, connectivity: int):
    lt, mt = labels.T, mask.T
    lt = _run_min(_run_min(lt, mt, big, False), mt, big, True)
    labels = _sweep(lt.T, mask, big, connectivity, False)
    return _sweep(labels, mask, big, connectivity, True)


def _label_one(mask, connectivity: int):
    """int32[H, W] ids of one bool[H, W] grid (the propagation loop)."""
    H, W = mask.shape
    big = jnp.int32(H * W + 1)
    start = jnp.where(mask, jnp.arange(1, H * W + 1, dtype=jnp.int32).reshape(H, W), big)

    def body(state):
        labels, _ = state
        new = _round(labels, mask, big, connectivity)
        return new, jnp.any(new != labels)

    labels, _ = jax.lax.while_loop(lambda s: s[1], body, (start, jnp.array(True)))
    return jnp.where(mask, labels, 0)


def _make_kernel(connectivity: int):
    """``_label_one`` whose batching rule maps over the batch (``lax.map``) instead of vectorising it.

    Vectorised, every scan step carries a ``[B, W]`` int32 slice and every round transposes whole
    int32 grids: far slower per map than one map at a time (docs/DECISIONS.md 2.4).
    """
    @jax.custom_batching.custom_vmap
    def kernel(mask):
        return _label_one(mask, connectivity)

    @kernel.def_vmap
    def kernel_batched(axis_size, in_batched, mask):
        del axis_size, in_batched          # one argument, batched whenever this rule runs
        return jax.lax.map(kernel, mask), True

    return kernel


_KERNELS = {4: _make_kernel(4), 8: _make_kernel(8)}


def label_components(mask, connectivity: int = 8):
    """int32[H, W] component ids (module docstring): 0 background, ``1 + min flat index`` per component.

    Args:
      mask: bool[H, W] (one grid; under ``jax.vmap`` the grids are labelled one after another).
      connectivity: static, 4 or 8.
    """
    if connectivity not in (4, 8):
        raise ValueError(f"label_components: connectivity must be 4 or 8, got {connectivity}")
    if jnp.ndim(mask) != 2:
        raise ValueError(f"label_components: mask must be bool[H, W] (one grid; vmap for a batch), got shape {jnp.shape(mask)}")
    if jnp.result_type(mask) != jnp.bool_:
        raise TypeError(f"label_components: mask must be bool, got dtype {jnp.result_type(mask)}")
    H, W = jnp.shape(mask)
    if H * W >= 2**31 - 2:
        raise ValueError(f"label_components: grid {H}x{W} too large for int32 ids")
    return _KERNELS[connectivity](jnp.asarray(mask))


def relabel_consecutive(labels) -> np.ndarray:
    """Host helper: int32 ids renumbered ``1..N`` in order of their current id (0 stays 0)."""
    labels = np.asarray(labels)
    ids, inverse = np.unique(labels, return_inverse=True)
    offset = 0 if ids.size and ids[0] == 0 else 1
    return (inverse.reshape(labels.shape) + offset).astype(np.int32)
