"""The published segmentations of the development maps as rows to beat (issue 41): MAORIS (Mielle et
al., ICRA 2018) and DuDe (Liu et al.), read from ``../shared/data/anchors`` (its README) and scored
by the project's metric (``roomseg_jax.metrics.segmentation_scores``) like every other row of Table I.

MAORIS segmented the plain map (its row is a ``plain`` row), DuDe the furnished one (a ``furnished``
row). A label image: MAORIS 8-bit gray, one gray level per room (0 none); DuDe RGB, one colour per
room (black none); none of them uses white or gray 205, which that reader skips. Test and evaluation
data only: the images are never copied into the project.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roomseg_jax import shared_data
from roomseg_jax.sim.maps_io import _colour_rooms   # the colour-per-room reader (no white / 205 in these files)

ANCHORS = {"MAORIS (published)": ("{}_maoris.png", "plain"),
           "DuDe (published)": ("{}_dude_furnitures.png", "furnished")}

__all__ = ["ANCHORS", "anchors_dir", "anchor_labels", "missing_message"]


def anchors_dir() -> Path | None:
    """``anchors/`` beside the real maps (``shared_data.ipa_maps_dir``), or None where absent."""
    maps = shared_data.ipa_maps_dir()
    d = None if maps is None else maps.parent / "anchors"
    return d if d is not None and (d / "README.md").is_file() else None


def missing_message() -> str:
    return ("published segmentations not found: expected an anchors/ folder (with its README.md) beside "
            f"the real maps ({shared_data.missing_message()}); the MAORIS and DuDe rows are left out")


def anchor_labels(path, gt: np.ndarray) -> np.ndarray:
    """int32[H, W] room labels of a published segmentation, one id per gray level / colour (black, no
    room: 0), through the one colour-per-room reader (``sim.maps_io``); ValueError naming the file
    when its size differs from the ground truth ``gt``'s."""
    return _colour_rooms(path, gt, "its ground truth")
