"""Tiny synthetic door images drawn with NumPy (rectangles): proves the training machinery in tests.

Not the training data of the committed weights (that is ``detector.dataset``, rendered scenes).
"""

from __future__ import annotations

import numpy as np


def toy_views(n: int, seed: int, size: int = 64) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """n images uint8[n,size,size,3] with 0-2 "doors" each, and their boxes / labels.

    Open door: a tall rectangle with a light frame and a dark interior; closed door: a tall
    saturated panel. Distractors: wide rectangles (no box).
    """
    rng = np.random.default_rng(seed)
    images = np.empty((n, size, size, 3), np.uint8)
    boxes, labels = [], []
    for i in range(n):
        img = np.full((size, size, 3), rng.integers(90, 200, 3), np.float32)
        img += rng.normal(0, 6, img.shape)
        for _ in range(rng.integers(0, 3)):  # wide distractor panels
            w, h = rng.integers(size // 3, size // 2), rng.integers(size // 8, size // 4)
            x, y = rng.integers(0, size - w), rng.integers(0, size - h)
            img[y:y + h, x:x + w] = rng.integers(20, 120, 3)
        bs, ls = [], []
        for _ in range(rng.integers(0, 3)):
            w, h = rng.integers(size // 8, size // 4), rng.integers(size // 3, size * 2 // 3)
            x, y = rng.integers(0, size - w), rng.integers(0, size - h)
            if bs and max(min(x + w, b[2]) - max(x, b[0]) for b in bs) > -2:
                continue  # keep doors apart
            label = int(rng.integers(0, 2))
            if label == 0:
                img[y:y + h, x:x + w] = (235, 235, 225)
                img[y + 2:y + h, x + 2:x + w - 2] = rng.integers(5, 40)
            else:
                img[y:y + h, x:x + w] = (150, 60, 30)
            bs.append((x, y, x + w, y + h))
            ls.append(label)
        images[i] = np.clip(img, 0, 255).astype(np.uint8)
        boxes.append(np.asarray(bs, np.float32).reshape(-1, 4))
        labels.append(np.asarray(ls, np.int64))
    return images, boxes, labels
