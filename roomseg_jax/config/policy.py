"""``policy``: the overall policy's rules (paper Sec. III-D and what this project adds to them;
``explore.policy`` uses them)."""

from __future__ import annotations

import dataclasses

from roomseg_jax.config.key import check, key

NEXT_ROOM_ORDERS = ("nearest", "tour")              # explore.rooms.topology.TopologyMap.next_room


@dataclasses.dataclass(frozen=True)
class PolicyParams:
    """The overall policy's rules (paper Sec. III-D and what this project adds to them)."""

    max_escapes: int = key(3, "escapes in a row before the room left is given up", lo=0)
    min_progress_cells: float = key(5.0, "a missed goal or route counts as progress when this much nearer "
                                    "(cells; one step)", lo=0.0, hi=1e4)
    min_room_cells: int = key(400, "regions judged from outside under this size are pockets or slivers "
                              "(cells; 1 m2)", lo=0)
    next_room_order: str = key("tour", "'tour': first room of the shortest open tour over the unexplored rooms; "
                               "'nearest': the paper's least route length (``TopologyMap.next_room``), which "
                               "leaves a room beside the path for a trip back", choices=NEXT_ROOM_ORDERS)
    skip_seen_rooms: bool = key(True, "a room seen whole through its door is marked explored, not visited")
    seen_from_anchors: bool = key(True, "... judged on the view from each of its anchors (seed and entry "
                                  "waypoints); false: from its seed alone, which may lie in another room")
    stop_check: bool = key(True, "'done' only when no room has unobserved space behind its doors: such a room is "
                           "reopened and visited again; false: the paper's stop (every node explored)")
    max_reopen: int = key(1, "times the stop check reopens one room before leaving it (reported)", lo=0)
    approach_unreachable: bool = key(True, "a frontier goal the planner cannot reach: drive to the reachable cell "
                                     "nearest it and scan there, once (``RoomPolicy._approach``); false: only "
                                     "blacklisted")
    view_goals: bool = key(True, "before a room closes, drive to the reachable cell that sees the most "
                           "never-observed floor of it and scan there (``explore/policy/views.py``)")
    view_min_cells: int = key(200, "... when that view reveals at least this many cells (0.5 m2)", lo=0)
    view_max_per_room: int = key(2, "... at most this many times per room", lo=0)
    view_max_pocket_cells: int = key(2000, "... into a pocket of unseen floor of at most this many cells (5 m2): "
                                     "a larger one is the unexplored rest of the building", lo=0)
    view_rays: int = key(180, "rays of a candidate view's 360-degree scan (2 degrees apart)", lo=1)
    view_spacing_cells: int = key(3, "candidate views: every this-many-th reachable cell", lo=1)
    view_near_share: float = key(0.8, "the nearest candidate whose gain is at least this share of the best",
                                 lo=0.0, lo_open=True, hi=1.0)
    view_radius_cells: float = key(3.0, "success radius of a view goal (cells; a frontier goal's is 0.5 m)",
                                   lo=0.0, lo_open=True, hi=1000.0)
    # issue 40 (``explore/policy/reachable_unknown.py``): the map-wide stop check and a room's mouth goal
    stop_map_check: bool = key(True, "before 'done': drive to never-observed space a scan from a reachable pose "
                               "sees (the last fallback), else end 'unexplored space left'; false: no such check")
    mouth_goals: bool = key(True, "before a room closes: drive to such space whose mouth touches the room (an exit "
                            "seen as a sliver)")
    stop_min_cells: int = key(200, "... such space counts from this many cells, and this many seen by the scan "
                              "from its view pose (0.5 m2)", lo=0)
    stop_sight_cells: int = key(20, "... its mouth within this many cells (1 m) of a reachable pose, through "
                                "seen-free cells", lo=0, hi=1000)

    def __post_init__(self):
        check(self)
