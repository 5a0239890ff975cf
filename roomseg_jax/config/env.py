"""``env``: the simulated robot and its RGB-D camera (paper Sec. IV-A; ``sim.env`` steps it).

``env.camera`` is the kernels' own ``CameraIntrinsics`` (``kernels/camera.py`` writes its keys,
kernels importing nothing outside kernels/); :class:`EnvParams` checks it when it is built.
"""

from __future__ import annotations

import dataclasses
import math

from roomseg_jax.config.key import check, key, require
from roomseg_jax.kernels.camera import CameraIntrinsics


@dataclasses.dataclass(frozen=True)
class EnvParams:
    """Static environment parameters (hashable; shapes and constants of the compiled step)."""

    camera: CameraIntrinsics = CameraIntrinsics()
    forward_m: float = key(0.25, "one forward step (m)", lo=0.0, lo_open=True, hi=5.0)
    turn_deg: float = key(30.0, "one turn (degrees); must divide 360: a scan is a whole number of turns",
                          lo=0.0, lo_open=True, hi=180.0)
    robot_radius_m: float = key(0.18, "robot radius (m)", lo=0.0, lo_open=True, hi=5.0)
    sensor_range_m: float = key(3.0, "depth points beyond this planar depth are dropped (m)", lo=0.0,
                                lo_open=True, hi=100.0)
    stride: int = key(2, "every stride-th pixel of a frame becomes a map point (the original: 2)", lo=1)
    motion_noise_m: float = key(0.0, "std of the true position error per forward step (m)", lo=0.0, hi=5.0)
    turn_noise_deg: float = key(0.0, "std of the true heading error per action (degrees)", lo=0.0, hi=180.0)
    depth_noise: float = key(0.0, "relative std of Gaussian depth noise", lo=0.0, hi=1.0)
    wall_fraction: float = key(0.6, "the wall-only map uses the top share of each frame", lo=0.0, lo_open=True,
                               hi=1.0)
    tall_band_m: tuple = key((2.35, 2.45), "(lo, hi) m: the wall-only map's top band keeps only points this "
                             "high: over any furniture (<= 2.3 m), under any ceiling (>= 2.5 m)")
    slide: bool = key(True, "a blocked forward move slides along the wall it meets (Habitat's allow_sliding), "
                      "else stays")

    @property
    def scan_views(self) -> int:
        """Turns (and views) of a 360-degree scan: 12 for 30-degree turns."""
        return int(round(360.0 / self.turn_deg))

    def __post_init__(self):
        check(self.camera)
        check(self)
        require(not (360.0 / self.turn_deg) % 1,
                f"turn_deg must divide 360 (a scan is a whole number of turns), got {self.turn_deg}")
        band = tuple(self.tall_band_m)
        require(len(band) == 2 and all(isinstance(b, (int, float)) and math.isfinite(b) for b in band)
                and 1.5 <= band[0] < band[1],
                f"tall_band_m must be (lo, hi) finite metres with 1.5 <= lo < hi (the top height band), "
                f"got {list(band)}")
