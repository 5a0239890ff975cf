"""``frontier``: within-room exploration (paper Sec. III-B; ``explore.policy.frontiers`` uses it)."""

from __future__ import annotations

import dataclasses

from roomseg_jax.config.key import check, key


@dataclasses.dataclass(frozen=True)
class FrontierParams:
    """Within-room exploration constants (paper Sec. III-B), cells unless named otherwise."""

    eps_cells: float = key(10.0, "DBSCAN neighbourhood radius (cells)", lo=0.0, lo_open=True, hi=1000.0)
    min_samples: int = key(15, "DBSCAN core-point size", lo=1)
    w_dist: float = key(1.0, "cost weight of the geodesic distance (per cell)", lo=0.0, hi=1e6)
    w_size: float = key(2.0, "cost weight of the cluster size (per cell)", lo=0.0, hi=1e6)
    door_thickness: int = key(3, "virtual wall thickness of a known door (cells)", lo=1)
    wave_inflate_cells: int = key(1, "obstacles dilated by this many cells (3x3 for 1) before the room's "
                                  "wavefront", lo=0)
    blacklist_radius: int = key(10, "cells around a tried goal whose frontier is ignored afterwards", lo=0)
    min_group_cells: int = key(10, "smallest leftover (DBSCAN noise) frontier group still worth a visit "
                               "(cells; 0.5 m)", lo=0)
    rim_min_unseen_cells: int = key(50, "a room's rim is a goal only with this much unseen space behind "
                                    "(cells; ``rim_goal``)", lo=0)

    def __post_init__(self):
        check(self)
