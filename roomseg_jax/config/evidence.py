"""``evidence``: a scan's door evidence, the detector's boxes and the ray gaps (paper Sec. III-A-1/2;
``explore.doors.evidence`` uses it)."""

from __future__ import annotations

import dataclasses
import math

from roomseg_jax.config.key import check, key, require


@dataclasses.dataclass(frozen=True)
class EvidenceParams:
    """Door evidence of one scan: jamb strips of the detector's boxes, ray-gap candidates (cells)."""

    strip_frac: float = key(0.15, "jamb strip width as a share of the box width (>= 2 px)", lo=0.0,
                            lo_open=True, hi=1.0)
    rows: tuple = key((0.3, 0.7), "(low, high): strip rows as shares of the box height (mid height)")
    jamb_depth_tol_m: float = key(0.3, "keep strip pixels this close to the strip's nearest depth (m)", lo=0.0,
                                  lo_open=True, hi=100.0)
    box_bucket: int = key(16, "masks are projected in batches of this many times a power of two", lo=1)
    n_rays: int = key(360, "stage 1 rays per scan (the original's)", lo=1)
    max_range: float = key(120.0, "stage 1 ray length (cells; the original's)", lo=0.0, lo_open=True, hi=1e4)
    gap: float = key(15.0, "stage 1 depth jump that makes a gap (cells; the original's)", lo=0.0, lo_open=True,
                     hi=1e4)
    free_radius: float = key(30.0, "stage 1 free-space radius (cells; the original's)", lo=0.0, lo_open=True,
                             hi=1e4)

    def __post_init__(self):
        check(self)
        rows = tuple(self.rows)
        require(len(rows) == 2 and all(isinstance(r, (int, float)) and math.isfinite(r) for r in rows)
                and 0.0 <= rows[0] < rows[1] <= 1.0,
                f"rows must be two fractions 0 <= low < high <= 1 of the box height, got {list(rows)}")
