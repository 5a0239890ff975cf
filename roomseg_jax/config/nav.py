"""``nav``: the planner's constants (paper Sec. III-E; ``explore.navigate`` uses them)."""

from __future__ import annotations

import dataclasses
import math

from roomseg_jax.config.key import check, key


@dataclasses.dataclass(frozen=True)
class NavParams:
    """Planner constants (cells / radians); static (hashable) so that they fold into the compile."""

    success_radius_cells: float = key(10.0, "a frontier goal is reached this near (cells; 0.5 m, the authors')",
                                      lo=0.0, lo_open=True, hi=1000.0)
    waypoint_radius_cells: float = key(3.0, "a door waypoint is reached this near (cells): on the waypoint's side",
                                       lo=0.0, lo_open=True, hi=1000.0)
    stg_radius_cells: float = key(5.0, "short-term goal within one forward step (cells)", lo=0.0, lo_open=True,
                                  hi=1000.0)
    turn_threshold_rad: float = key(float(math.radians(15.0)), "turn toward the short-term goal beyond this "
                                    "heading error (rad)", lo=0.0, lo_open=True, hi=math.pi)
    plan_inflate_cells: int = key(3, "obstacle inflation for planning (cells): robot radius 0.18 m = 3.6 cells, "
                                  "less the ~1 cell the obstacle map is fatter", lo=0)
    tight_inflate_cells: int = key(2, "inflation when no path exists at plan_inflate_cells (cells; "
                                   "``plan_field``)", lo=0)
    replan_every: int = key(5, "steps between distance-field recomputations", lo=1)
    stuck_frac: float = key(0.8, "a forward move that advances less than this share of a step is a collision",
                            lo=0.0, lo_open=True, hi=1.0)
    source_radius_cells: int = key(2, "goal disk used as the distance field's sources (cells)", lo=0)
    plan_window_cells: int = key(320, "plan on a window this big (cells; 16 m) around robot and goal when both "
                                 "fit (0: whole map)", lo=0)
    window_margin_cells: int = key(40, "... with this much room (cells; 2 m) around both, else on the whole map",
                                   lo=0)
    window_levels: int = key(3, "windows of plan_window_cells x 1, 2, 4 ...: the smallest that fits (1: one size)",
                             lo=1)

    def __post_init__(self):
        check(self)
