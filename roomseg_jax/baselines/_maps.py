"""ipa-style map helpers for the offline segmenters: free mask and label images (reading: sim/maps_io.py).

ipa format (../shared/data/README.md): 8-bit gray, free space >= 250, anything darker is wall,
furniture or unknown; 0.05 m per pixel.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from roomseg_jax.sim.maps_io import read_gray

__all__ = ["FREE_MIN_GRAY", "IPA_RESOLUTION_M", "free_mask", "label_colours", "read_gray", "write_labels"]

FREE_MIN_GRAY = 250  # ipa maps: free space >= 250 (the source client's threshold)
IPA_RESOLUTION_M = 0.05


def free_mask(gray: np.ndarray) -> np.ndarray:
    """bool[H, W] free cells of an ipa map (gray >= 250)."""
    return np.asarray(gray) >= FREE_MIN_GRAY


def label_colours(labels: np.ndarray) -> np.ndarray:
    """uint8[H, W, 3] BGR picture of the labels (black = 0), neighbouring rooms in different colours
    (``roomseg_jax.viz.colour_labels``: a colouring of the room adjacency graph; deterministic)."""
    from roomseg_jax.viz import colour_labels
    return colour_labels(labels)


def write_labels(out_dir, labels: np.ndarray) -> tuple[Path, Path]:
    """Write ``labels.npy`` (int32) and ``labels.png`` (one colour per room) into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    npy, png = out_dir / "labels.npy", out_dir / "labels.png"
    np.save(npy, labels.astype(np.int32))
    cv2.imwrite(str(png), label_colours(labels))
    return npy, png
