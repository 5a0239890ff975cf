"""Merging rules of the Voronoi segmentation (ipa_room_segmentation ``mergeRooms``; Bormann et al. 2016, Sec. III-C).

The cut lines of the Voronoi method over-segment rooms (corridors fall into slices, furniture makes
pockets). Each segment keeps its area and, per neighbour id, the number of distinct neighbouring
pixels it touches ("neighbour statistics"; id 0 = wall / not free). Five rules run in order over the
segments sorted by ascending area; after every merge the scan restarts from the smallest segment:

a) one neighbour, area < ``max_area_m2``, wall ratio <= 0.75 -> merge into that neighbour;
b) area < 2 m^2 and the largest-border neighbour takes > 20 % of the perimeter (unless that neighbour's
   wall ratio > 0.8);
c) one neighbour (or one neighbour holds > 98 % of the perimeter), wall ratio > 0.5, border > 15 %
   (unless the target has > 2 neighbours and its two largest borders hold < 95 % of its perimeter);
d) a neighbour shares > 20 % of the perimeter (or > 10 % with a matching wall ratio), and the
   target sees > 10 % of its own perimeter on this segment;
e) the largest-border neighbour holds > 40 % of the perimeter.
"""

from __future__ import annotations

import numpy as np

__all__ = ["neighbour_statistics", "merge_segments"]

_OFFSETS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]


def neighbour_statistics(labels: np.ndarray) -> dict[int, dict[int, int]]:
    """For each segment id a: {neighbour id b: number of distinct pixels of label b 8-adjacent to a}; b = 0 is wall."""
    h, w = labels.shape
    padded = np.pad(labels, 1)  # outside the image counts as wall
    index = np.arange(padded.size).reshape(padded.shape)
    centre = padded[1:-1, 1:-1]
    pairs = []
    for dr, dc in _OFFSETS:
        other = padded[1 + dr:h + 1 + dr, 1 + dc:w + 1 + dc]
        sel = (centre > 0) & (other != centre)
        pairs.append(np.stack([centre[sel], index[1 + dr:h + 1 + dr, 1 + dc:w + 1 + dc][sel]], 1))
    pairs = np.unique(np.concatenate(pairs), axis=0)  # each neighbouring pixel counted once per segment
    flat = padded.ravel()
    triples, counts = np.unique(np.stack([pairs[:, 0], flat[pairs[:, 1]]], 1), axis=0, return_counts=True)
    stats: dict[int, dict[int, int]] = {int(a): {} for a in np.unique(labels[labels > 0])}
    for (a, b), n in zip(triples.tolist(), counts.tolist()):
        stats[a][b] = n
    return stats


class _Segment:
    """One segment during merging: id, area (m^2), neighbour ids (rooms only), border statistics."""

    def __init__(self, sid: int, area_m2: float, stats: dict[int, int]):
        self.id, self.area = sid, area_m2
        self.stats = dict(stats)
        self.neighbours = {k for k in stats if k != 0}

    def perimeter(self) -> int:
        return sum(self.stats.values())

    def ratio(self, other_id: int) -> float:
        p = self.perimeter()
        return self.stats.get(other_id, 0) / p if p else 0.0

    def _by_border(self) -> list[tuple[int, int]]:
        # the source inverts the map (border -> id): equal borders keep the largest id
        inverse = {}
        for k in sorted(self.stats):
            inverse[self.stats[k]] = k
        return sorted(inverse.items(), key=lambda kv: -kv[0])

    def largest_border_neighbour(self) -> int:
        order = self._by_border()
        if not order:
            return 0
        if order[0][1] == 0 and len(order) > 1:  # walls excluded where a room neighbour exists
            return order[1][1]
        return order[0][1]

    def border_ratio_of_largest(self, n_rooms: int) -> float:
        value, counter, p = 0, 0, self.perimeter()
        for border, sid in self._by_border():
            if counter >= n_rooms:
                break
            value += border
            counter += sid != 0
        return value / p if p else 0.0


def _merge_pair(segs: list[_Segment], target: _Segment, merged: _Segment, owner: dict[int, int]) -> None:
    target.area += merged.area
    target.neighbours = (target.neighbours | merged.neighbours) - {target.id, merged.id}
    for k, v in merged.stats.items():
        if k != target.id:
            target.stats[k] = target.stats.get(k, 0) + v
    target.stats.pop(merged.id, None)
    segs.remove(merged)
    segs.sort(key=lambda s: s.area)
    for s in segs:
        if merged.id in s.neighbours:
            s.neighbours.discard(merged.id)
            if s is not target:
                s.neighbours.add(target.id)
        if merged.id in s.stats:
            s.stats[target.id] = s.stats.get(target.id, 0) + s.stats.pop(merged.id)
    owner[merged.id] = target.id


def _target_a(s, find, max_area_m2):
    if len(s.neighbours) == 1 and s.area < max_area_m2 and s.ratio(0) <= 0.75:
        return find(s.largest_border_neighbour())


def _target_b(s, find, _):
    best = s.largest_border_neighbour()
    if s.area < 2.0 and s.ratio(best) > 0.2:
        t = find(best)
        if t is not None and t.ratio(0) <= 0.8:
            return t


def _target_c(s, find, _):
    best = s.largest_border_neighbour()
    if ((len(s.neighbours) == 1 or s.border_ratio_of_largest(1) > 0.98) and s.ratio(0) > 0.5
            and s.ratio(best) > 0.15):
        t = find(best)
        if t is not None and not (len(t.neighbours) > 2 and t.border_ratio_of_largest(2) < 0.95):
            return t


def _target_d(s, find, _):
    wall = s.ratio(0)
    for _, sid in s._by_border():
        if sid == 0:
            continue
        r = s.ratio(sid)
        if r > 0.2 or (r > 0.1 and 1 - 2 * r - 0.05 < wall < 1 - r):
            t = find(sid)
            if t is not None and t.ratio(s.id) > 0.1:
                return t


def _target_e(s, find, _):
    best = s.largest_border_neighbour()
    if s.ratio(best) > 0.4:
        return find(best)


def merge_segments(labels: np.ndarray, cell_m2: float, max_area_m2: float = 12.5) -> np.ndarray:
    """Apply rules a) - e) to ``labels int32[H, W]`` (0 = no segment); returns the merged labels int32[H, W]."""
    ids, counts = np.unique(labels[labels > 0], return_counts=True)
    stats = neighbour_statistics(labels)
    segs = sorted((_Segment(int(i), int(n) * cell_m2, stats[int(i)]) for i, n in zip(ids, counts)),
                  key=lambda s: s.area)  # stable: equal areas keep id order
    owner: dict[int, int] = {}

    def find(sid):
        return next((s for s in segs if s.id == sid), None)

    for rule in (_target_a, _target_b, _target_c, _target_d, _target_e):
        i = 0
        while i < len(segs):
            target = rule(segs[i], find, max_area_m2)
            if target is not None and target is not segs[i]:
                _merge_pair(segs, target, segs[i], owner)
                i = 0
            else:
                i += 1
    lut = np.arange(int(labels.max(initial=0)) + 1, dtype=np.int32)
    for sid in list(owner):
        root = sid
        while root in owner:
            root = owner[root]
        lut[sid] = root
    return lut[labels]
