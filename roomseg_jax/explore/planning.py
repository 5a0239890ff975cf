"""The planner's field (paper Sec. IV-A), on the device: each agent's geodesic distance to its goal
on its own map, obstacles and collision marks inflated by ``plan_inflate_cells`` (or by
``tight_inflate_cells`` and then without the marks where that leaves no path), unknown counted as
free, plus the goal's ``avoid`` cells; solved on a window around robot and goal where the path fits
in one (``plan_field_windowed``), and written into the batch's plans in place (``plan_into``).
``navigate.make_rollout`` calls it for the agents whose plan is due.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import jax
import jax.numpy as jnp

from roomseg_jax.morphology import window_ladder

if TYPE_CHECKING:
    from roomseg_jax.explore.navigate import NavParams


def _disk(shape, center, radius):
    rr = jnp.arange(shape[0], dtype=jnp.float32)[:, None] + 0.5
    cc = jnp.arange(shape[1], dtype=jnp.float32)[None, :] + 0.5
    return (rr - center[0]) ** 2 + (cc - center[1]) ** 2 <= radius * radius


def _inflate(mask, cells: int):
    if cells <= 0:
        return mask
    k = 2 * cells + 1
    return jax.lax.reduce_window(mask, False, jax.lax.bitwise_or, (k, k), (1, 1), "SAME")


def _field(obstacle, collision, goal, pose, inflate_cells: int, params: NavParams, distance_fn, avoid):
    shape = obstacle.shape
    # collision marks are contact points, not seen geometry: inflating them like obstacles would
    # seal the narrow passage the robot is trying to get through
    blocked = _inflate(obstacle, inflate_cells)
    if collision is not None:   # None, not zeros: XLA would constant-fold a window over a constant
        blocked = blocked | _inflate(collision, 1)
    if avoid is not None:
        blocked = blocked | avoid
    sources = _disk(shape, goal, params.source_radius_cells + 0.5)
    # the robot may stand inside the inflation margin after a bump, even on a cell that wall points
    # spilled into: keep its own cell's neighbourhood and its free disk traversable
    # likewise a goal inside the margin (a door waypoint near a jamb) joins the free space around it
    open_ = ~obstacle if avoid is None else ~obstacle & ~avoid
    trav = (~blocked | sources | (_disk(shape, pose[:2], inflate_cells + 1.5) & open_)
            | (_disk(shape, goal, inflate_cells + 1.5) & open_) | _disk(shape, pose[:2], 1.5))
    return distance_fn(trav, sources)


def plan_field(obstacle, collision, goal, pose, params: NavParams, distance_fn, avoid=None):
    """float32[H, W] geodesic distance (cells) to the goal disk for one agent; ``avoid`` bool[H, W]:
    extra blocked cells, not inflated (a room's door walls: a 3-cell line no 4-connected path crosses).

    Obstacles are inflated by ``plan_inflate_cells``; when that leaves the robot no path to the goal, the
    field is planned once more with ``tight_inflate_cells`` (the bare robot radius on the map, no
    margin), and then without the collision marks, before the goal is given up. Why: a gap the robot
    drove through can close on its map once the scan there has seen the furniture beside it, and
    marks that seal the only way are a passage the robot bumped in, not a wall (the bump recovery
    should try the next heading); without both the robot stands boxed in and gives its rooms up
    (measurements: docs/DECISIONS.md 7.3)."""
    shape = obstacle.shape
    r = jnp.clip(pose[0].astype(jnp.int32), 0, shape[0] - 1)
    c = jnp.clip(pose[1].astype(jnp.int32), 0, shape[1] - 1)

    def unless_found(d, plan):
        return jax.lax.cond(jnp.isfinite(d[r, c]), lambda: d, plan)

    d = _field(obstacle, collision, goal, pose, params.plan_inflate_cells, params, distance_fn, avoid)
    if params.tight_inflate_cells < params.plan_inflate_cells:
        d = unless_found(d, lambda: _field(obstacle, collision, goal, pose, params.tight_inflate_cells,
                                           params, distance_fn, avoid))
    # collision marks that seal the only way (a narrow passage bumped in) are dropped last: the
    # bump recovery then tries the next heading instead of the goal being given up
    return unless_found(d, lambda: _field(obstacle, None, goal, pose,
                                          min(params.tight_inflate_cells, params.plan_inflate_cells),
                                          params, distance_fn, avoid))


def plan_field_windowed(obstacle, collision, goal, pose, params: NavParams, distance_fn, avoid=None,
                        extent=None):
    """:func:`plan_field` on a square window when the robot and the goal both lie
    ``window_margin_cells`` inside one and the window holds a path at the full inflation; otherwise
    on the whole map (fallbacks included). float32[H, W], ``inf`` outside the window. The window is
    the smallest of ``plan_window_cells`` x 1, 2, 4, ... (``window_levels`` sizes, each smaller than the
    map) that fits. ``extent`` int[2]: the agent's own map within a padded grid (the window stays
    inside it, so padding changes nothing). Why: a field costs time in proportion to the area it
    covers, while most goals (the room's frontiers) lie a few metres away and the routes between
    rooms of a large building span a part of it. A map no bigger than the first window is planned
    whole (figures: docs/DECISIONS.md 7.9, 7.10). The rollout writes the same field into its batch
    of plans in place (:func:`plan_into`)."""
    dist = jnp.full((1,) + tuple(obstacle.shape), jnp.inf, jnp.float32)
    return plan_into(dist, 0, lambda: obstacle, collision, goal, pose, params, distance_fn, avoid, extent)[0]


def run_if(pred, fn: Callable, x):
    """``fn(x)`` where ``pred`` (bool[]), else ``x``: a ``while_loop`` of at most one trip.

    Why not ``lax.cond``: when one branch updates a large operand in place and the other returns it,
    XLA's copy insertion copies the operand, at every level of nested conditionals; a while loop
    updates its carry in place (docs/DECISIONS.md 8.16)."""
    return jax.lax.while_loop(lambda s: s[0], lambda s: (jnp.zeros((), bool), fn(s[1])),
                              (jnp.asarray(pred, bool), x))[1]


def plan_into(dist, b, obstacle_fn: Callable, collision, goal, pose, params: NavParams, distance_fn,
              avoid=None, extent=None):
    """``dist`` float32[B, H, W] with ``dist[b]`` replaced by :func:`plan_field_windowed`'s field.

    ``obstacle_fn() -> bool[H, W]`` is called inside each branch, so that a windowed plan reads only
    its window of the map. The window's field is pasted into ``dist`` in place, and the whole map is
    planned only when no window holds a path. Every branch is a :func:`run_if` on ``dist``, so that
    no conditional copies the batch (docs/DECISIONS.md 8.12, 8.16)."""
    shape = dist.shape[1:]
    sizes = window_ladder(params.plan_window_cells, shape[0], shape[1], params.window_levels)

    def whole(d):
        return d.at[b].set(plan_field(obstacle_fn(), collision, goal, pose, params, distance_fn, avoid))

    if not sizes:
        return whole(dist)
    extent = jnp.asarray(shape if extent is None else extent, jnp.int32)
    m = float(params.window_margin_cells)
    lo = jnp.minimum(pose[:2], goal) - m
    hi = jnp.maximum(pose[:2], goal) + m
    r = jnp.clip(pose[0].astype(jnp.int32), 0, shape[0] - 1)
    c = jnp.clip(pose[1].astype(jnp.int32), 0, shape[1] - 1)

    def placed(size):
        """(fits, start): the window holds robot and goal with their margin; its corner."""
        win = jnp.asarray(size, jnp.float32)
        # the agent's map no bigger than the window along an axis: the window covers it from 0
        fits = jnp.all((hi - lo <= win) | (extent <= jnp.asarray(size, jnp.int32)))
        limit = jnp.maximum(extent - jnp.asarray(size, jnp.int32), 0)
        return fits, jnp.clip(jnp.floor(0.5 * (lo + hi - win)).astype(jnp.int32), 0, limit)

    def attempt(size, start):
        """(dist, planned): the window's field pasted when the robot's cell is inside and finite
        there; else ``dist`` unchanged (no path inside the window at the full inflation: the whole
        map decides, with its detours and fallbacks)."""
        def plan(state):
            d, _ = state
            off = start.astype(jnp.float32)
            cut = lambda x: jax.lax.dynamic_slice(x, (start[0], start[1]), size)  # noqa: E731
            f = _field(cut(obstacle_fn()), cut(collision), goal - off, pose.at[:2].add(-off), params.plan_inflate_cells,
                       params, distance_fn, None if avoid is None else cut(avoid)).astype(jnp.float32)
            wr, wc = r - start[0], c - start[1]
            inside = (wr >= 0) & (wr < size[0]) & (wc >= 0) & (wc < size[1])
            ok = inside & jnp.isfinite(f[jnp.clip(wr, 0, size[0] - 1), jnp.clip(wc, 0, size[1] - 1)])
            paste = lambda d: jax.lax.dynamic_update_slice(d.at[b].set(jnp.inf), f[None], (b, start[0], start[1]))  # noqa: E731
            return run_if(ok, paste, d), ok
        return plan

    levels = [(size,) + placed(size) for size in sizes]
    fits = jnp.stack([f for _, f, _ in levels])
    # the smallest window that fits is tried; none fits, or it holds no path: the whole map
    pick = jnp.where(jnp.any(fits), jnp.argmax(fits), len(levels))
    planned = jnp.zeros((), bool)
    for level, (size, _, start) in enumerate(levels):
        dist, planned = run_if(pick == level, attempt(size, start), (dist, planned))
    return run_if(~planned, whole, dist)
