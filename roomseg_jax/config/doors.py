"""``doors``: door extraction from the scan's evidence (paper Sec. III-A; ``explore.doors`` uses it)."""

from __future__ import annotations

import dataclasses

from roomseg_jax.config.key import check, key, ordered


@dataclasses.dataclass(frozen=True)
class DoorParams:
    """Door extraction parameters (cells unless the name says metres)."""

    min_door_width_m: float = key(0.6, "narrowest accepted door (m; the original: (0.5, 1.0] m)", lo=0.0,
                                  lo_open=True, hi=10.0)
    max_door_width_m: float = key(1.3, "widest accepted door (m)", lo=0.0, lo_open=True, hi=10.0)
    snap_radius: int = key(3, "candidate -> nearest wall cell within this many cells", lo=0)
    jamb_run_cells: int = key(4, "the snapped cell may lie this far back from the jamb's end (cells)", lo=0)
    match_radius_cells: int = key(2, "fused: a ray candidate needs door points this near (cells; original: 2)",
                                  lo=0)
    behind_fraction: float = key(0.7, "the wall must continue behind both jambs on this share (``_wall_behind``)",
                                 lo=0.0, hi=1.0)
    corner_jambs: bool = key(True, "... or meet a crossing wall (a door beside a corner)")
    crossing_reach: float = key(1.0, "the crossing wall's tolerance (cells; tilted chords fail it)", lo=0.0,
                                hi=1000.0)
    dedup_cells: float = key(8.0, "mid points nearer than this: the same door (cells; original: 8)", lo=0.0,
                             hi=1e4)
    parallel_dedup_cells: float = key(25.0, "... or parallel, this near and not separated by an obstacle (cells)",
                                      lo=0.0, hi=1e4)
    waypoint_factor: float = key(0.85, "waypoint at mid +- factor x width along the normal", lo=0.0,
                                 lo_open=True, hi=100.0)
    waypoint_shrink: float = key(0.9, "shrink by this factor until the cell is usable", lo=0.0, lo_open=True,
                                 hi=1.0)
    waypoint_tries: int = key(12, "shrinks tried before the waypoint is given up", lo=1)

    def __post_init__(self):
        check(self)
        ordered(self, "min_door_width_m", "max_door_width_m", "door widths")
