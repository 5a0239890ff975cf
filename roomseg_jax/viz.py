"""Pictures of an episode: rooms, doors, waypoints, the topology graph and the robot's path.

:func:`overlay` returns a BGR uint8 image (OpenCV order, ready for ``cv2.imwrite``) in the label
grid's pixel frame, scaled up by ``scale`` for small maps. Colours are fixed per room id, so the
same labels always give the same picture.
"""

from __future__ import annotations

import cv2
import numpy as np


def palette(n: int) -> np.ndarray:
    """uint8[n + 1, 3] BGR colours; row 0 (no room) is black. Golden-angle hues, fixed."""
    hues = (np.arange(n) * 137.508) % 180
    hsv = np.stack([hues, np.full(n, 150), np.full(n, 230)], -1).astype(np.uint8)[None]
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0]
    return np.concatenate([np.zeros((1, 3), np.uint8), bgr])


def _pt(rc, scale: int) -> tuple[int, int]:
    return int(round(float(rc[1]) * scale)), int(round(float(rc[0]) * scale))


def overlay(labels: np.ndarray, free: np.ndarray, obstacle: np.ndarray, topo=None,
            path: np.ndarray | None = None, scale: int | None = None) -> np.ndarray:
    """BGR uint8[H*s, W*s, 3]: labels int[H, W] coloured, free (unlabelled) light grey, obstacles dark grey;
    doors (red), their waypoints (blue), graph edges between room centres (green), path (yellow)."""
    h, w = labels.shape
    scale = scale or max(1, int(np.ceil(600 / max(h, w))))
    pal = palette(int(labels.max(initial=0)))
    img = np.full((h, w, 3), 255, np.uint8)
    img[free] = (215, 215, 215)
    img[labels > 0] = pal[labels[labels > 0]]
    img[obstacle & (labels == 0)] = (70, 70, 70)
    img = cv2.resize(img, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    if path is not None and len(path) > 1:
        pts = np.array([_pt(p, scale) for p in path], np.int32)
        cv2.polylines(img, [pts], False, (0, 200, 255), max(1, scale // 2))
    if topo is not None:
        centres = {}
        for n, d in topo.graph.nodes(data=True):
            lab = d.get("label")
            if lab:
                rr, cc = np.nonzero(labels == lab)
                if len(rr):
                    centres[n] = (rr.mean(), cc.mean())
        for u, v in {(min(a, b), max(a, b)) for a, b in topo.graph.edges()}:
            if u in centres and v in centres:
                cv2.line(img, _pt(centres[u], scale), _pt(centres[v], scale), (0, 160, 0), max(1, scale // 2))
        for d in topo.doors.values():
            cv2.line(img, _pt(d.ends[0], scale), _pt(d.ends[1], scale), (0, 0, 230), max(2, scale))
            for wp in d.waypoints:
                cv2.circle(img, _pt(wp, scale), max(2, scale), (230, 60, 0), -1)
        for n, c in centres.items():
            cv2.circle(img, _pt(c, scale), max(3, 2 * scale), (0, 120, 0), -1)
    return img
