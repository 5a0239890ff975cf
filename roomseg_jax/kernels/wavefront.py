"""Bounded wavefront expansion (paper Sec. III-B): a room's Map Close List and its frontier cells.

``bounded_wavefront(free, blocked, unknown, seed) -> (region, frontier)``:

* ``region``: the cells reachable from ``seed`` through *traversable* cells, ``free & ~blocked``,
  8-connected. ``blocked`` holds the virtual door walls (each detected door drawn 3 cells thick),
  so the wave never leaves the current room; the region is the room's segment (its MCL).
* ``frontier``: unknown cells with at least one 8-neighbour in ``region``.

Seed: the seed cell always belongs to the region (the robot stands on it, whatever the map says),
and the wave goes on from it through traversable cells only; with ``include_seed=False`` a seed on
a non-traversable cell gives an empty region instead. A seed outside the map gives an empty
region and frontier (concrete seeds outside the map raise ``ValueError`` at the Python boundary).

Method: the grid is bit-packed (``bitgrid``, 32 cells a word). Each round fills along row runs
(both ways), then sweeps down the rows and back up, each row gaining the traversable cells
8-adjacent to the reached cells of the row before (vertical and diagonal steps); rounds repeat
until nothing changes (``lax.while_loop``). One round follows a path made of a row run, then any
descent, then any ascent (each with diagonal steps), however long, so the rounds grow with the
number of turns of the paths, not with their length: 3-4 rounds on 480x480 building maps.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.kernels import bitgrid as bg


def _round(reach, passable):
    """Row runs both ways, then a sweep down and a sweep up the rows with 8-neighbour steps."""
    reach = bg.fill_rows(reach, passable)
    reach = bg.sweep_rows(reach, passable, reverse=False)
    return bg.sweep_rows(reach, passable, reverse=True)


def flood_packed(seed_words, passable_words):
    """uint32[H, Wp]: the 8-connected closure of ``seed_words`` inside ``passable_words`` (packed)."""
    def body(state):
        reach, _ = state
        new = _round(reach, passable_words)
        return new, jnp.any(new != reach)

    reach, _ = jax.lax.while_loop(lambda state: state[1], body, (seed_words & passable_words, jnp.array(True)))
    return reach


def _check(free, blocked, unknown, seed) -> None:
    for name, a in (("free", free), ("blocked", blocked), ("unknown", unknown)):
        if jnp.ndim(a) != 2:
            raise ValueError(f"bounded_wavefront: {name} must be bool[H, W] (one map; vmap for a batch), got shape {jnp.shape(a)}")
        if jnp.result_type(a) != jnp.bool_:
            raise TypeError(f"bounded_wavefront: {name} must be bool, got dtype {jnp.result_type(a)}")
    if not (jnp.shape(free) == jnp.shape(blocked) == jnp.shape(unknown)):
        raise ValueError(f"bounded_wavefront: free, blocked, unknown shapes differ: "
                         f"{jnp.shape(free)}, {jnp.shape(blocked)}, {jnp.shape(unknown)}")
    if jnp.shape(seed) != (2,) or not jnp.issubdtype(jnp.result_type(seed), jnp.integer):
        raise ValueError(f"bounded_wavefront: seed must be int[2] (row, col), got {jnp.result_type(seed)}{list(jnp.shape(seed))}")
    if not isinstance(seed, jax.core.Tracer):
        s, (H, W) = np.asarray(seed), jnp.shape(free)
        if not (0 <= s[0] < H and 0 <= s[1] < W):
            raise ValueError(f"bounded_wavefront: seed {tuple(int(v) for v in s)} is outside the {H}x{W} map")


def bounded_wavefront(free, blocked, unknown, seed, *, include_seed: bool = True):
    """Region reachable from ``seed`` and its frontier (module docstring; paper Sec. III-B).

    Args:
      free: bool[H, W], cells known free.
      blocked: bool[H, W], cells the wave may not enter (virtual door walls).
      unknown: bool[H, W], cells not yet explored.
      seed: int32[2], ``(row, col)`` of the robot's cell.
      include_seed: static; True: the seed cell is in the region even when not traversable.

    Returns:
      ``(region bool[H, W], frontier bool[H, W])``.
    """
    _check(free, blocked, unknown, seed)
    H, W = jnp.shape(free)
    seed = jnp.asarray(seed, jnp.int32)
    traversable = jnp.asarray(free) & ~jnp.asarray(blocked)
    seed_words = bg.point(H, W, seed[0], seed[1])
    passable = bg.pack(traversable)
    if include_seed:
        passable = passable | seed_words
    reach = flood_packed(seed_words, passable)
    frontier = bg.pack(jnp.asarray(unknown)) & bg.dilate8(reach)
    return bg.unpack(reach, W), bg.unpack(frontier, W)
