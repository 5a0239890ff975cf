"""Geodesic distance fields on occupancy grids: an eikonal raster-scan (fast sweeping) solver.

``geodesic_distance(traversable, sources)`` solves ``|grad u| = 1`` on the traversable cells with
``u = 0`` on the sources: the distance field the paper's planner takes from scikit-fmm (see the
notes on the original implementation, "Planner and actions").  Units: cells, centre to centre.

Stencil.  Each cell takes the smallest value over the triangles it forms with one axial and one
diagonal neighbour.  With ``a`` the axial value, ``b`` the diagonal one and ``d = a - b``, the
first-order update through the edge ``a-b`` is ``a + sqrt(1 - d^2)`` for ``0 <= d <= 1/sqrt2``,
else ``a + 1`` (``d < 0``) or ``b + sqrt2`` (``d > 1/sqrt2``); this equals
``min(a + sqrt(1 - clip(d, 0, 1/sqrt2)^2), b + sqrt2)``, and of two triangles sharing ``a`` the one
with the smaller ``b`` wins, so a row update needs one ``sqrt`` per cell.

Sweeps.  A row sweep visits the rows in order (``lax.scan``) and updates a whole row at once from
the row before it: triangles (N, NW), (N, NE) going down, (S, SW), (S, SE) going up.  Column sweeps
do the same on the transposed grid.  One round is these four sweeps; every direction of travel
lies in the 90-degree cone of one sweep, so each turn of a shortest path between cones costs at
most one more round.  Rounds repeat until three sweeps in a row change nothing by more than
``TOLERANCE`` cells (a sweep repeated at once changes nothing, so three quiet sweeps after the
last change mean all four are at their fixed point), capped at ``max_rounds``; in a batch each
map stops on its own.

A triangle counts only when its axial neighbour is traversable, so a path never squeezes
diagonally between two obstacles that touch at a corner: reachability is 4-connected, as for
scikit-fmm and for a robot of non-zero size.

Batching.  With the batch as the leading axis a row scan is slow on XLA:CPU, so a
``jax.custom_batching.custom_vmap`` rule runs ``jax.vmap(geodesic_distance)`` with the maps on the
minor axis ``[H, W, B]``: one scan step updates one row of every map.

Inside the solver blocked cells hold ``-1`` and unreached cells the finite ``_BIG`` (``inf - inf``
would be NaN); ``inf`` is written only at the end.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

TOLERANCE = 0.01         # cells: a sweep that lowers no value by more than this is "quiet"
MAX_ROUNDS = 64          # default cap on rounds of four sweeps (building maps need ~4-9)
_BIG = 1e30              # "not reached yet"; finite so that differences never give NaN
_REACHED = 1e29          # values below this are real distances
_BLOCKED = -1.0          # marks non-traversable cells inside the solver
_SQRT2 = math.sqrt(2.0)
_INV_SQRT2 = 1.0 / _SQRT2


def geodesic_distance(traversable: jax.Array, sources: jax.Array, *,
                      max_rounds: int = MAX_ROUNDS) -> jax.Array:
    """Distance in cells from the nearest source through traversable cells (CONTRACT).

    Args:
      traversable: bool[H, W], cells a path may pass through.
      sources: bool[H, W], cells at distance 0.  Sources on non-traversable cells are ignored.
      max_rounds: static cap on sweep rounds (four sweeps each); the solver stops earlier once
        converged.  A path that turns between sweep cones more often than this is left unfinished.

    Returns:
      float32[H, W]: Euclidean-accurate geodesic distance (first-order eikonal on the 8-neighbour
      stencil; mean relative error ~0.15% against scikit-fmm on building maps), ``0`` on the
      sources, exactly ``inf`` on non-traversable cells and on cells with no 4-connected path to a
      source.  No effective source (none, or all blocked) gives ``inf`` everywhere: inside a batch
      that is a valid answer ("no goal"), so it is not an error.

    Raises:
      TypeError / ValueError: wrong dtype, rank or shape, before tracing.

    Batch with ``jax.vmap`` (any combination of batched arguments; see the module docstring).
    """
    _check_inputs(traversable, sources)
    if not isinstance(max_rounds, int) or max_rounds < 1:
        raise ValueError(f"geodesic_distance: max_rounds must be a positive int, got {max_rounds!r}")
    return _geodesic_core(traversable, sources, jnp.int32(max_rounds))


def _check_inputs(traversable, sources) -> None:
    for name, x in (("traversable", traversable), ("sources", sources)):
        shape, dtype = getattr(x, "shape", None), getattr(x, "dtype", None)
        if shape is None or dtype is None:
            raise TypeError(f"geodesic_distance: {name} must be an array, got {type(x).__name__}")
        if len(shape) != 2:
            raise ValueError(f"geodesic_distance: {name} must be 2-D [H, W] (batch with jax.vmap), "
                             f"got shape {tuple(shape)}")
        if dtype != np.bool_:
            raise TypeError(f"geodesic_distance: {name} must be bool, got dtype {dtype}")
        if min(shape) < 1:
            raise ValueError(f"geodesic_distance: {name} is empty, shape {tuple(shape)}")
    if tuple(traversable.shape) != tuple(sources.shape):
        raise ValueError(f"geodesic_distance: traversable {tuple(traversable.shape)} and sources "
                         f"{tuple(sources.shape)} must have the same shape")


@jax.custom_batching.custom_vmap
def _geodesic_core(traversable, sources, max_rounds):
    return _solve(traversable[..., None], sources[..., None], max_rounds)[..., 0]


@_geodesic_core.def_vmap
def _geodesic_core_vmap(axis_size, in_batched, traversable, sources, max_rounds):
    """Batch rule: maps onto the minor axis, solve once, batch back to the front."""
    trav_b, src_b, rounds_b = in_batched
    if rounds_b:
        max_rounds = jnp.max(max_rounds)
    if not trav_b:
        traversable = jnp.broadcast_to(traversable, (axis_size,) + traversable.shape)
    if not src_b:
        sources = jnp.broadcast_to(sources, (axis_size,) + sources.shape)
    out = _solve(jnp.moveaxis(traversable, 0, -1), jnp.moveaxis(sources, 0, -1), max_rounds)
    return jnp.moveaxis(out, -1, 0), True


def _solve(trav: jax.Array, src: jax.Array, max_rounds: jax.Array) -> jax.Array:
    """bool[H, W, B] x2, int32 -> float32[H, W, B]; rounds of four sweeps until quiet.

    Each map stops on its own (``quiet[b]``, frozen from the next round on), so a map's result
    does not depend on the other maps of its batch: vmap equals the per-map loop bit for bit.
    """
    u = jnp.where(trav, jnp.where(src, 0.0, _BIG), _BLOCKED).astype(jnp.float32)
    u = jnp.pad(u, ((1, 1), (1, 1), (0, 0)), constant_values=_BLOCKED)  # a blocked frame
    n_maps = u.shape[-1]

    def cond(carry):
        _, rounds, quiet = carry
        return (rounds < max_rounds) & jnp.any(quiet < 3)

    def body(carry):
        u, rounds, quiet = carry
        active = quiet < 3                                  # bool[B]
        changed = []
        for transpose in (False, True):
            u = jnp.swapaxes(u, 0, 1) if transpose else u
            for reverse in (False, True):
                u, ch = _sweep(u, active, reverse)
                changed.append(ch)
            u = jnp.swapaxes(u, 0, 1) if transpose else u
        for ch in changed:
            quiet = jnp.where(ch, 0, quiet + 1)
        return u, rounds + 1, quiet

    init = (u, jnp.int32(0), jnp.zeros((n_maps,), jnp.int32))
    u, _, _ = jax.lax.while_loop(cond, body, init)
    u = u[1:-1, 1:-1]
    return jnp.where((u >= 0.0) & (u < _REACHED), u, jnp.inf)


def _sweep(u: jax.Array, active: jax.Array, reverse: bool) -> tuple[jax.Array, jax.Array]:
    """One sweep over the rows of u float32[H+2, W+2, B] (framed), each row from the previous.

    Only maps with ``active[b]`` change.  Returns the new u and bool[B]: some value of map b fell
    by more than TOLERANCE.
    """
    def step(carry, row):
        prev, changed = carry
        new = jnp.where(active, _row_update(prev, row), row)
        return (new, changed | jnp.any(new < row - TOLERANCE, axis=0)), new

    init = (u[-1] if reverse else u[0], jnp.zeros(active.shape, bool))  # frame rows: blocked
    (_, changed), inner = jax.lax.scan(step, init, u[1:-1], reverse=reverse)
    return jnp.concatenate([u[:1], inner, u[-1:]]), changed


def _row_update(prev: jax.Array, row: jax.Array) -> jax.Array:
    """New values of a framed row float32[W+2, B] from the framed row before it (stencil above)."""
    reached = jnp.where(prev < 0.0, _BIG, prev)          # blocked neighbours count as unreached
    a = reached[1:-1]                                     # axial neighbour
    b = jnp.minimum(reached[:-2], reached[2:])           # better of the two diagonal neighbours
    d = jnp.clip(a - b, 0.0, _INV_SQRT2)
    diagonal = jnp.where(prev[1:-1] < 0.0, _BIG, b + _SQRT2)   # no corner cutting
    cand = jnp.minimum(a + jnp.sqrt(1.0 - d * d), diagonal)
    old = row[1:-1]
    new = jnp.where(old < 0.0, old, jnp.minimum(old, cand))
    return row.at[1:-1].set(new)
