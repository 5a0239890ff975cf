"""Registry of the offline room segmenters: the ipa ports (Bormann et al., ICRA 2016) and the
project's door + passage rule (``passages``, the active method's cut rule on a complete map).

``get_segmenter(name)(occupancy_free bool[H, W], resolution_m, **params) -> int32[H, W]`` labels, 0 = no room.
Modules are imported on demand so that importing the registry stays cheap.
"""

from __future__ import annotations

import importlib

SEGMENTER_NAMES = ("morphological", "distance", "voronoi", "passages")


def get_segmenter(name: str):
    """The ``segment`` function of the offline method ``name`` (one of SEGMENTER_NAMES)."""
    if name not in SEGMENTER_NAMES:
        raise ValueError(f"unknown segmentation method {name!r}; expected one of {', '.join(SEGMENTER_NAMES)}")
    return importlib.import_module(f"roomseg_jax.baselines.{name}").segment


__all__ = ["SEGMENTER_NAMES", "get_segmenter"]
