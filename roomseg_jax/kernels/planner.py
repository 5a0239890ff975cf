"""Local planning on a distance-to-goal field: obstacle inflation, short-term goal, steering action.

The paper's navigator (after Active Neural SLAM; notes "Planner and actions"): geodesic distance to
the goal on the obstacle map dilated by the robot's size, a short-term goal that is the best cell
within 5 cells of the robot, and "turn until the heading error is under 15 degrees, then move
forward".  All three are pure, jit- and vmap-safe, one robot each.

Conventions (docs/INTERFACES.md): poses are ``(row, col, heading)`` in cells and radians, heading 0
along +col, positive toward +row; cell ``(r, c)`` has its centre at ``(r + 0.5, c + 0.5)``.
Action ids: FORWARD=0, TURN_LEFT=1 (heading decreases), TURN_RIGHT=2, STOP=3.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

FORWARD, TURN_LEFT, TURN_RIGHT, STOP = 0, 1, 2, 3
GOAL_RADIUS_CELLS = 5                     # the original's short-term goal window
TURN_THRESHOLD_RAD = math.radians(15.0)   # the original's heading tolerance
_SLACK_CELLS = 1.5                        # discretisation slack of the local-consistency test


def inflate(obstacle: jax.Array, radius_cells: float) -> jax.Array:
    """bool[H, W] -> bool[H, W]: obstacles dilated by a disc of ``radius_cells`` (static).

    A cell becomes an obstacle when an obstacle cell lies at offset ``(dr, dc)`` with
    ``dr^2 + dc^2 <= radius_cells^2``: the cells the robot's centre must avoid for a robot of that
    radius (0.18 m / 0.05 m = 3.6 cells in the default world).  ``radius_cells < 1`` returns the map.
    """
    _check_map("inflate", "obstacle", obstacle, np.bool_)
    radius = _static_number("inflate", "radius_cells", radius_cells)
    if radius < 0:
        raise ValueError(f"inflate: radius_cells must be >= 0, got {radius}")
    disc = disc_offsets(radius)
    if len(disc) == 1:
        return obstacle
    k = int(np.abs(disc).max())
    kernel = np.zeros((2 * k + 1, 2 * k + 1), np.float32)
    kernel[disc[:, 0] + k, disc[:, 1] + k] = 1.0
    hits = jax.lax.conv_general_dilated(obstacle.astype(jnp.float32)[None, None], jnp.asarray(kernel)[None, None],
                                        window_strides=(1, 1), padding=[(k, k), (k, k)])
    return hits[0, 0] > 0.5


def disc_offsets(radius_cells: float) -> np.ndarray:
    """int[K, 2]: the offsets ``(dr, dc)`` with ``dr^2 + dc^2 <= radius_cells^2`` (host helper)."""
    k = int(math.floor(radius_cells))
    dr, dc = np.mgrid[-k:k + 1, -k:k + 1]
    inside = dr ** 2 + dc ** 2 <= radius_cells ** 2 + 1e-9
    return np.stack([dr[inside], dc[inside]], axis=1)


def short_term_goal(dist: jax.Array, pose: jax.Array, radius_cells: int = GOAL_RADIUS_CELLS) -> jax.Array:
    """float32[2] (row, col) centre of the best cell within ``radius_cells`` of the robot.

    Args:
      dist: float32[H, W], distance to the goal in cells (``geodesic_distance``; ``inf`` = no way).
      pose: float32[3], ``(row, col, heading)`` in cells / radians.
      radius_cells: static int, the window radius (the original uses 5).

    Among the cells whose centre lies within ``radius_cells`` of the robot and whose distance is
    finite, returns the one with the smallest distance.  A cell counts only if it is *locally
    consistent*: ``dist[cell] >= dist[robot] - |cell - robot| - 1.5``; a cell across a thin wall
    breaks this (the field there is smaller than any straight move could reach), so the robot is
    never sent into a wall.  When the robot's own cell has no finite distance (it stands in the
    inflated margin) the test is skipped.  Ties go to the first cell in row-major order.  When no
    cell qualifies the robot's own position is returned (never NaN).
    """
    _check_map("short_term_goal", "dist", dist, np.floating)
    _check_vector("short_term_goal", "pose", pose, 3)
    radius = _static_number("short_term_goal", "radius_cells", radius_cells)
    if radius < 0 or radius != int(radius):
        raise ValueError(f"short_term_goal: radius_cells must be a non-negative int, got {radius_cells}")
    radius = int(radius)
    H, W = dist.shape
    pos = pose[:2].astype(jnp.float32)
    size = (min(2 * radius + 1, H), min(2 * radius + 1, W))
    cell = jnp.floor(pos).astype(jnp.int32)
    start = jnp.clip(cell - radius, 0, jnp.array([H - size[0], W - size[1]]))
    window = jax.lax.dynamic_slice(dist.astype(jnp.float32), start, size)
    rr, cc = jnp.meshgrid(jnp.arange(size[0]), jnp.arange(size[1]), indexing="ij")
    centres = jnp.stack([rr + start[0], cc + start[1]], -1).astype(jnp.float32) + 0.5  # [h, w, 2]
    gap = jnp.linalg.norm(centres - pos, axis=-1)
    own = dist[jnp.clip(cell[0], 0, H - 1), jnp.clip(cell[1], 0, W - 1)].astype(jnp.float32)
    consistent = jnp.where(jnp.isfinite(own), window >= own - gap - _SLACK_CELLS, True)
    ok = (gap <= radius) & jnp.isfinite(window) & consistent
    best = jnp.argmin(jnp.where(ok, window, jnp.inf).ravel())
    target = centres.reshape(-1, 2)[best]
    return jnp.where(jnp.any(ok) & jnp.all(jnp.isfinite(pos)), target, jnp.nan_to_num(pos))


def steer_action(pose: jax.Array, target_rc: jax.Array, turn_threshold_rad: float = TURN_THRESHOLD_RAD,
                 stop_radius_cells: float = 0.5) -> jax.Array:
    """int32 action toward ``target_rc`` float32[2] (row, col) from ``pose`` float32[3].

    Heading error ``e = wrap(atan2(dr, dc) - heading)`` in ``(-pi, pi]``: ``|e| < turn_threshold_rad``
    -> FORWARD; ``e > 0`` (target toward +heading) -> TURN_RIGHT; else TURN_LEFT.  A target within
    ``stop_radius_cells`` of the robot -> STOP.  Non-finite inputs -> STOP; never an invalid id.
    """
    _check_vector("steer_action", "pose", pose, 3)
    _check_vector("steer_action", "target_rc", target_rc, 2)
    pose = pose.astype(jnp.float32)
    delta = target_rc.astype(jnp.float32) - pose[:2]
    error = _wrap(jnp.arctan2(delta[0], delta[1]) - pose[2])
    turn = jnp.where(error > 0, TURN_RIGHT, TURN_LEFT)
    action = jnp.where(jnp.abs(error) < turn_threshold_rad, FORWARD, turn)
    near = jnp.hypot(delta[0], delta[1]) < stop_radius_cells
    finite = jnp.all(jnp.isfinite(pose)) & jnp.all(jnp.isfinite(delta))
    return jnp.where(near | ~finite, STOP, action).astype(jnp.int32)


def _wrap(angle: jax.Array) -> jax.Array:
    """Angle in radians wrapped to (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - angle, 2.0 * jnp.pi)


def _check_map(fn, name, x, kind) -> None:
    shape, dtype = getattr(x, "shape", None), getattr(x, "dtype", None)
    if shape is None or dtype is None:
        raise TypeError(f"{fn}: {name} must be an array, got {type(x).__name__}")
    if len(shape) != 2 or min(shape) < 1:
        raise ValueError(f"{fn}: {name} must be a non-empty 2-D [H, W] map (batch with jax.vmap), "
                         f"got shape {tuple(shape)}")
    if not np.issubdtype(dtype, kind):
        raise TypeError(f"{fn}: {name} must have dtype {np.dtype(kind).name if kind is np.bool_ else 'float'}, "
                        f"got {dtype}")


def _check_vector(fn, name, x, n) -> None:
    shape = getattr(x, "shape", None)
    if shape is None:
        raise TypeError(f"{fn}: {name} must be an array, got {type(x).__name__}")
    if tuple(shape) != (n,):
        raise ValueError(f"{fn}: {name} must have shape ({n},) (batch with jax.vmap), got {tuple(shape)}")
    if not np.issubdtype(x.dtype, np.number):
        raise TypeError(f"{fn}: {name} must be numeric, got {x.dtype}")


def _static_number(fn, name, x) -> float:
    if isinstance(x, jax.core.Tracer):
        raise TypeError(f"{fn}: {name} sets array shapes, so it must be a static Python number "
                        "(use static_argnames or functools.partial), got a traced value")
    return float(x)
