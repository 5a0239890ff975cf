"""``passages``: room boundaries where free space narrows without a door (beyond the paper: open
plans, corridor sections; ``explore.rooms.passages`` and ``explore.rooms.split`` use it)."""

from __future__ import annotations

import dataclasses

from roomseg_jax.config.key import check, key, ordered


@dataclasses.dataclass(frozen=True)
class PassageParams:
    """Where free space narrows enough to be a room boundary (metres unless named otherwise)."""

    enabled: bool = key(True, "false: rooms are bounded by doors only (the paper's segmentation)")
    online: bool = key(True, "also cut the room being explored, after each scan (``room_split``): its parts are "
                       "explored as rooms; false: cut on the final map only")
    online_every_cells: int = key(200, "... tried again once the room's region grew this much (cells: 0.5 m2) ...",
                                  lo=1)
    online_growth: float = key(0.1, "... and by this share of itself (a big region costs more: fewer tries)",
                               lo=0.0, hi=100.0)
    min_passage_width_m: float = key(0.5, "narrower openings are doors' business (or none at all) (m)", lo=0.0,
                                     lo_open=True, hi=100.0)
    max_passage_width_m: float = key(3.5, "widest cut: open-plan openings of homes and offices (m)", lo=0.0,
                                     lo_open=True, hi=100.0)
    axis_window_cells: int = key(12, "the clearance must be the least within this many cells along the axis",
                                 lo=1)
    max_ratio: float = key(0.7, "cut width <= max_ratio x the larger side's inscribed diameter", lo=0.0,
                           lo_open=True, hi=1.0)
    min_side_ratio: float = key(0.6, "the smaller side's inscribed diameter >= this x the cut width", lo=0.0,
                                hi=100.0)
    min_area_m2: float = key(2.0, "each side of a cut at least this big (m2)", lo=0.0, hi=1e6)
    reach_m: float = key(3.0, "the sides' inscribed circles are measured this near the cut, at most ... (m)",
                         lo=0.0, lo_open=True, hi=1000.0)
    reach_factor: float = key(1.5, "... and within this many cut widths (a corridor beside a room is a corridor)",
                              lo=0.0, lo_open=True, hi=1000.0)
    nms_factor: float = key(0.0, "a candidate this many widths from a clearer cut is the same narrowing (0: off)",
                            lo=0.0, hi=1000.0)
    wall_gaps: bool = key(True, "also cut along a wall line across its gap (``wall_gaps``)")
    stub_cells: int = key(3, "a wall stub beside a gap is at least this long (cells: 15 cm) ...", lo=1)
    stub_side_cells: int = key(6, "... with free space this near on both sides (cells; a partition's end)", lo=1)
    wall_tips: bool = key(True, "a gap may also end at a partition meeting the line across it")
    gap_score: float = key(1.0, "wall-gap cuts rank with clearance cuts of this narrowness", lo=0.0, hi=1000.0)
    tall_ends: bool = key(True, "on a robot's map: both ends of a cut on structure that reaches the ceiling (a "
                          "tall shelf or wardrobe narrows a room, bounds none)")
    thickness: int = key(3, "cut line thickness (cells), as a door's virtual wall", lo=1)

    def __post_init__(self):
        check(self)
        ordered(self, "min_passage_width_m", "max_passage_width_m", "passage widths")
