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
    """uint8[H, W, 3] a distinct, deterministic colour per label (black = 0): label x odd constant mod 2^24."""
    code = (labels.astype(np.uint64) * np.uint64(2654435761)) % np.uint64(1 << 24)
    code = np.where(labels > 0, np.maximum(code, 1), 0)
    return np.stack([(code >> s) & 0xFF for s in (16, 8, 0)], -1).astype(np.uint8)


def write_labels(out_dir, labels: np.ndarray) -> tuple[Path, Path]:
    """Write ``labels.npy`` (int32) and ``labels.png`` (one colour per room) into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    npy, png = out_dir / "labels.npy", out_dir / "labels.png"
    np.save(npy, labels.astype(np.int32))
    cv2.imwrite(str(png), label_colours(labels))
    return npy, png
