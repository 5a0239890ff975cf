"""The configuration tree's value rules (ranges, choices, relations between fields), without jax.

One rule set per section of ``explore.config.Config``. Each section's parameter class calls
:func:`check` from its ``__post_init__``, and the command line calls :func:`check_values` on the
resolved flat keys (``config_keys.DEFAULTS`` with the user's overrides) before jax loads, so that
``--set runner.min_room_m2=-1`` is refused in a fraction of a second with the same message the
tree gives (issue 18). A rule reads the section's fields by name; the message names the field,
what was expected and what was given.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

DOOR_SOURCES = ("detector", "rays", "gt", "none")   # explore.door_sources implements each
NEXT_ROOM_ORDERS = ("nearest", "tour")              # explore.topology.TopologyMap.next_room


class _Fields:
    """A section's values by attribute, from a parameter object or a {name: value} mapping."""

    def __init__(self, source: Any):
        self._source = source

    def __getattr__(self, name: str) -> Any:
        src = self._source
        return src[name] if isinstance(src, Mapping) else getattr(src, name)


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _positive(v: _Fields, *names: str) -> None:
    for n in names:
        x = getattr(v, n)
        _require(math.isfinite(x) and x > 0, f"{n} must be positive, got {x}")


def _at_least(v: _Fields, lo: float, *names: str) -> None:
    for n in names:
        x = getattr(v, n)
        _require(math.isfinite(x) and x >= lo, f"{n} must be >= {lo}, got {x}")


def _fraction(v: _Fields, *names: str, closed_low: bool = False) -> None:
    """Each in (0, 1] (or [0, 1] with ``closed_low``)."""
    for n in names:
        x = getattr(v, n)
        ok = (0.0 <= x <= 1.0) if closed_low else (0.0 < x <= 1.0)
        _require(ok, f"{n} must be in {'[' if closed_low else '('}0, 1], got {x}")


def _widths(v: _Fields, what: str) -> None:
    _require(0 < v.min_width_m < v.max_width_m,
             f"{what} widths: need 0 < min_width_m < max_width_m, got {v.min_width_m}, {v.max_width_m}")


def _camera(v: _Fields) -> None:
    _require(v.width > 0 and v.height > 0, f"camera size must be positive, got {v.width}x{v.height}")
    _require(0.0 < v.hfov_deg < 180.0, f"hfov_deg must be in (0, 180), got {v.hfov_deg}")
    _positive(v, "height_m", "max_depth_m")


def _env(v: _Fields) -> None:
    _positive(v, "forward_m", "robot_radius_m", "sensor_range_m")
    _require(0 < v.turn_deg <= 180 and not (360.0 / v.turn_deg) % 1,
             f"turn_deg must divide 360 (a scan is a whole number of turns), got {v.turn_deg}")
    _at_least(v, 1, "stride")
    _at_least(v, 0.0, "motion_noise_m", "turn_noise_deg", "depth_noise")
    _fraction(v, "wall_fraction")
    band = tuple(v.tall_band_m)
    _require(len(band) == 2 and 1.5 <= band[0] < band[1],
             f"tall_band_m must be (lo, hi) metres with 1.5 <= lo < hi (the top height band), got {list(band)}")


def _nav(v: _Fields) -> None:
    _positive(v, "success_radius_cells", "waypoint_radius_cells", "stg_radius_cells", "turn_threshold_rad")
    _at_least(v, 0, "inflate_cells", "tight_inflate_cells", "source_radius_cells", "window_cells",
              "window_margin_cells")
    _at_least(v, 1, "replan_every", "window_levels")
    _fraction(v, "stuck_frac")


def _frontier(v: _Fields) -> None:
    _positive(v, "eps_cells")
    _at_least(v, 1, "min_samples", "door_thickness")
    _at_least(v, 0, "w_dist", "w_size", "inflate_cells", "blacklist_radius", "min_group_cells",
              "rim_min_unseen_cells")


def _policy(v: _Fields) -> None:
    _require(v.next_room_order in NEXT_ROOM_ORDERS,
             f"next_room_order must be one of {NEXT_ROOM_ORDERS}, got {v.next_room_order!r}")
    _at_least(v, 0, "max_escapes", "min_room_cells", "max_reopen", "min_progress_cells", "view_min_cells",
              "view_max_per_room", "view_max_pocket_cells", "stop_min_cells", "stop_sight_cells")
    _at_least(v, 1, "view_rays", "view_spacing_cells")
    _fraction(v, "view_near_share")
    _positive(v, "view_radius_cells")


def _doors(v: _Fields) -> None:
    _widths(v, "door")
    _at_least(v, 0, "snap_radius", "jamb_run_cells", "match_radius_cells", "crossing_reach", "dedup_cells",
              "parallel_dedup_cells", "vision_min_points")
    _fraction(v, "behind_fraction", closed_low=True)
    _positive(v, "waypoint_factor")
    _fraction(v, "waypoint_shrink")
    _at_least(v, 1, "waypoint_tries")


def _evidence(v: _Fields) -> None:
    _fraction(v, "strip_frac")
    rows = tuple(v.rows)
    _require(len(rows) == 2 and 0.0 <= rows[0] < rows[1] <= 1.0,
             f"rows must be two fractions 0 <= low < high <= 1 of the box height, got {list(rows)}")
    _positive(v, "jamb_depth_tol_m", "max_range", "gap", "free_radius")
    _at_least(v, 1, "box_bucket", "n_rays")


def _passages(v: _Fields) -> None:
    _widths(v, "passage")
    _fraction(v, "max_ratio")
    _at_least(v, 0.0, "min_side_ratio", "min_area_m2", "nms_factor", "gap_score", "online_growth")
    _positive(v, "reach_m", "reach_factor")
    _at_least(v, 1, "window_cells", "stub_cells", "stub_side_cells", "thickness", "online_every_cells")


def _runner(v: _Fields) -> None:
    _require(v.door_source in DOOR_SOURCES, f"door_source must be one of {DOOR_SOURCES}, got {v.door_source!r}")
    _require(v.step_budget is None or v.step_budget > 0, f"step_budget must be positive, got {v.step_budget}")
    _at_least(v, 0.0, "steps_per_m2", "min_budget", "label_grow_cells", "gt_door_range_cells")
    _at_least(v, 1, "frontier_goal_steps", "rollout_cap")
    _require(v.min_room_m2 >= 0, f"min_room_m2 must be >= 0 (0: keep every region), got {v.min_room_m2}")
    _require(v.size_buckets >= 0, f"size_buckets must be >= 0 (0: no buckets), got {v.size_buckets}")
    _require(v.devices >= 0, f"devices must be >= 0 (0: all local devices, 1: no sharding), got {v.devices}")
    _require(v.max_idle >= 1 and v.max_unmoved >= 1,
             f"max_idle and max_unmoved must be at least 1, got {v.max_idle} and {v.max_unmoved}")
    _require(v.compact_min >= 1, f"compact_min must be at least 1, got {v.compact_min}")
    _require(0.0 < v.wake_fraction <= 1.0, f"wake_fraction must be in (0, 1], got {v.wake_fraction}")


RULES: dict[str, Callable[[_Fields], None]] = {
    "env.camera": _camera, "env": _env, "nav": _nav, "frontier": _frontier, "policy": _policy,
    "doors": _doors, "evidence": _evidence, "passages": _passages, "runner": _runner,
}


def check(section: str, params: Any) -> None:
    """Raises ``ValueError`` when a field of ``params`` (a section's parameter object, or a
    {field: value} mapping) breaks the rules of ``section`` (a dotted section path, e.g. "env.camera")."""
    RULES[section](_Fields(params))


def check_values(values: Mapping[str, Any]) -> None:
    """Every section's rules over resolved flat keys {"runner.min_room_m2": 1.0, ...} (all keys of
    the tree present). Raises ``ValueError("config section S: ...")`` as the tree would."""
    for section, rule in RULES.items():
        prefix = section + "."
        fields = {k[len(prefix):]: v for k, v in values.items()
                  if k.startswith(prefix) and "." not in k[len(prefix):]}
        try:
            rule(_Fields(fields))
        except ValueError as e:
            raise ValueError(f"config section {section}: {e}") from None
