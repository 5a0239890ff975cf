"""The bounded wavefront and distance of the episodes that just scanned (paper Sec. III-B), batched
on the device, and one episode's again with other walls (the selector's ``recompute``).

The batch is padded to a power of two (few compiled shapes); a padding slot is all blocked.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.types import ScanContext


def batched_regions(ctxs: Sequence[ScanContext], walls: Sequence[np.ndarray], robots: Sequence[np.ndarray],
                    inflate_cells: int, wave: Callable | None = None, distance: Callable | None = None):
    """(region, frontier bool[nb, H, W], dist float32[nb, H, W], seeds int32[nb, 2]) of the episodes
    ``ctxs`` with their ``walls`` bool[H, W], each from its robot's cell ``robots`` (row, col), ``nb``
    the next power of two; ``wave`` / ``distance``: kernel overrides (tests)."""
    h, w = ctxs[0].free.shape
    nb = 1 << (len(ctxs) - 1).bit_length()
    free_in = np.zeros((nb, h, w), bool)
    blocked = np.ones((nb, h, w), bool)
    unknown = np.zeros((nb, h, w), bool)
    seeds = np.zeros((nb, 2), np.int32)
    for j, ctx in enumerate(ctxs):
        free_in[j], blocked[j], unknown[j] = fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored,
                                                                 walls[j], inflate_cells)
        seeds[j] = fr.wave_seed(free_in[j], robots[j])
        free_in[j, seeds[j, 0], seeds[j, 1]] = True  # the wave starts there even when boxed in
    region, frontier = fr.room_regions(free_in, blocked, unknown, seeds, wave)
    return region, frontier, fr.robot_distances(region | frontier, seeds, distance), seeds


class EpisodeWavefront:
    """One episode's wavefront with other walls (``types.Recompute``): a batch of one, not the whole
    padded batch again, on this scan's map ``ctx``; ``seed`` int[2]: the robot's wave seed."""

    def __init__(self, ctx: ScanContext, seed: np.ndarray, inflate_cells: int, wave: Callable | None = None,
                 distance: Callable | None = None):
        self.ctx, self.seed, self.inflate_cells = ctx, seed, inflate_cells
        self.wave, self.distance = wave, distance

    def __call__(self, walls: np.ndarray, seed_rc: Sequence[float] | None = None, distances: bool = False):
        """(region, frontier) bool[H, W] with ``walls`` bool[H, W], from the robot or from the cell
        ``seed_rc``; with ``distances``, (region, frontier, dist) as the batched call gives them."""
        ctx = self.ctx
        fi, bl, un = fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored, walls, self.inflate_cells)
        seed = self.seed if seed_rc is None else fr.wave_seed(fi, np.asarray(seed_rc, np.float64))
        fi[seed[0], seed[1]] = True
        r, f = fr.room_regions(fi[None], bl[None], un[None], seed[None], self.wave)
        if not distances:
            return r[0], f[0]
        return r[0], f[0], fr.robot_distances(r | f, seed[None], self.distance)[0]
