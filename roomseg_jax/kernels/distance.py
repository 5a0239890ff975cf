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
most one more round.  Sweeping stops once three sweeps in a row lowered no value by more than
``TOLERANCE`` (1%) of itself and reached no new cell: a sweep repeated at once changes nothing, so
three quiet sweeps after the last change (and the first four sweeps always run) leave all four at
their fixed point up to that tolerance.
``max_rounds`` caps the rounds; on building maps the stopping rule ends after 3-5 rounds
(docs/DECISIONS.md 2.1).  The tests also check two serpentine maps whose shortest paths turn
through 8-9 doorways.

A triangle counts only when its axial neighbour is traversable, so a path never squeezes
diagonally between two obstacles that touch at a corner: reachability is 4-connected, as for
scikit-fmm and for a robot of non-zero size.

Batching.  A custom ``vmap`` rule (``jax.custom_batching.custom_vmap``) runs the maps of a batch
one after the other with ``lax.map``: one 480x480 map (0.9 MB) stays in the L2 cache during a
sweep, a batch on the minor or leading axis does not (docs/DECISIONS.md 2.2).
Each map also stops after its own number of rounds, so vmap equals the per-map loop bit for bit.

Inside the solver unreached cells hold the finite ``_BIG`` and blocked cells ``_BLOCKED``
(``inf - inf`` would be NaN); ``inf`` is written only at the end.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

TOLERANCE = 0.01         # a sweep that lowers no value by more than 1% of it is "quiet"
MAX_ROUNDS = 64          # default cap on rounds of four sweeps (building maps need 3-5)
_BIG = 1e30              # "not reached yet"; finite so that differences never give NaN
_REACHED = 1e29          # values below this are real distances
_BLOCKED = 3e30          # non-traversable cells: above every reached or unreached value ...
_REACHED_MAX = 2e30      # ... so "value > _REACHED_MAX" tells a blocked cell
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
      stencil; mean relative error ~0.12% against scikit-fmm on 480x480 building maps), ``0`` on the
      sources, exactly ``inf`` on non-traversable cells and on cells with no 4-connected path to a
      source.  No effective source (none, or all blocked) gives ``inf`` everywhere: inside a batch
      that is a valid answer ("no goal"), so it is not an error.

    Raises:
      TypeError / ValueError: wrong dtype, rank or shape, before tracing.

    Batch with ``jax.vmap`` (any combination of batched arguments; see the module docstring).
    Cost: ~6 ms of CPU time per 480x480 building map; against scikit-fmm see BENCHMARKS.md
    (``python -m roomseg_jax.benchmarks.table --only geodesic``).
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
    return _solve(traversable, sources, max_rounds)


@_geodesic_core.def_vmap
def _geodesic_core_vmap(axis_size, in_batched, traversable, sources, max_rounds):
    """Batch rule: one map after the other (``lax.map``), each with its own stopping round."""
    trav_b, src_b, rounds_b = in_batched
    if not trav_b:
        traversable = jnp.broadcast_to(traversable, (axis_size,) + traversable.shape)
    if not src_b:
        sources = jnp.broadcast_to(sources, (axis_size,) + sources.shape)
    if not rounds_b:
        max_rounds = jnp.broadcast_to(max_rounds, (axis_size,))
    return jax.lax.map(lambda args: _solve(*args), (traversable, sources, max_rounds)), True


def _solve(trav: jax.Array, src: jax.Array, max_rounds: jax.Array) -> jax.Array:
    """bool[H, W] x2, int32 -> float32[H, W]: rounds of four sweeps until three in a row are quiet."""
    u = jnp.where(trav, jnp.where(src, 0.0, _BIG), _BLOCKED).astype(jnp.float32)

    def cond(carry):
        _, rounds, quiet = carry
        return (rounds < max_rounds) & (quiet < 3)

    def body(carry):
        u, rounds, quiet = carry
        for transpose in (False, True):
            u = u.T if transpose else u
            for reverse in (False, True):
                sweep = functools.partial(_sweep, reverse=reverse)
                u, changed = jax.lax.cond(quiet < 3, sweep, _skip, u)
                quiet = jnp.where(changed, 0, quiet + 1)
            u = u.T if transpose else u
        return u, rounds + 1, quiet

    # quiet starts at -1 so that the first four sweeps all run, whatever they change
    u, _, _ = jax.lax.while_loop(cond, body, (u, jnp.int32(0), jnp.int32(-1)))
    return jnp.where(u < _REACHED, u, jnp.inf)


def _skip(u: jax.Array) -> tuple[jax.Array, jax.Array]:
    return u, jnp.bool_(False)


def _sweep(u: jax.Array, reverse: bool) -> tuple[jax.Array, jax.Array]:
    """One sweep over the rows of u float32[H, W], each row from the one before it.

    Returns the new u and whether some value fell by more than the relative TOLERANCE (a newly
    reached cell always counts).
    """
    def step(carry, row):
        prev, fell = carry
        new = _row_update(prev, row)
        return (new, fell | (new * (1.0 + TOLERANCE) < row)), new

    init = (jnp.full(u.shape[1:], _BLOCKED, u.dtype), jnp.zeros(u.shape[1:], bool))
    (_, fell), out = jax.lax.scan(step, init, u, reverse=reverse)
    return out, jnp.any(fell)


def _row_update(prev: jax.Array, row: jax.Array) -> jax.Array:
    """New values of a row float32[W] from the row before it (the stencil's upper half)."""
    edge = jnp.full((1,), _BIG, prev.dtype)
    b = jnp.minimum(jnp.concatenate([edge, prev[:-1]]), jnp.concatenate([prev[1:], edge]))
    d = jnp.clip(prev - b, 0.0, _INV_SQRT2)              # better diagonal b, axial prev
    diagonal = jnp.where(prev > _REACHED_MAX, _BIG, b + _SQRT2)   # no corner cutting
    cand = jnp.minimum(prev + jnp.sqrt(1.0 - d * d), diagonal)
    return jnp.where(row > _REACHED_MAX, row, jnp.minimum(row, cand))
