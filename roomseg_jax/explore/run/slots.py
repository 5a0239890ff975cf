"""Batch compaction: as episodes end, the running ones move into a smaller device batch.

Under vmap a finished agent is still rendered and mapped every step, so once at most half the device
batch is still running, the runner gathers the running episodes' slots (environment state,
navigation state, scenes) into a batch of the next power of two (at least ``compact_min``), padded
with held-still copies, and remaps each episode's slot. An agent's step does not depend on its slot
or the batch size, so the episodes are the same; each new batch size compiles the rollout once.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def compact_size(n_live: int, batch: int, minimum: int) -> int:
    """Device batch for ``n_live`` running episodes in a batch of ``batch`` slots: the next power of
    two (at least ``minimum``) when that at least halves the batch, else ``batch`` (each new size
    costs one compile of the rollout, so only big steps pay off)."""
    nb = max(minimum, 1 << (n_live - 1).bit_length())
    return nb if 2 * nb <= batch else batch


def batch_sizes(batch: int, compact: bool, minimum: int) -> list[int]:
    """Every device batch size a run that starts with ``batch`` episodes may use, largest first."""
    sizes, todo = {batch}, [batch]
    while compact and todo:
        b = todo.pop()
        for nb in {compact_size(n, b, minimum) for n in range(1, b + 1)} - sizes:
            sizes.add(nb)
            todo.append(nb)
    return sorted(sizes, reverse=True)


def take_slots(env, live: list, nb: int, state, nav, scenes):
    """(state, nav, scenes) of a batch of ``nb`` slots: the ``live`` episodes' slots first (each
    episode's ``slot`` is remapped), then padding copies of the first, not live, so that they hold
    still and count no steps. ``env``: the ``EnvAdapter`` (its ``take`` picks state slots)."""
    idx = np.array([e.slot for e in live] + [live[0].slot] * (nb - len(live)))
    nav = jax.tree.map(lambda x: x[idx], nav)
    pad = jnp.asarray(np.arange(nb) >= len(live))
    nav = nav.replace(live=nav.live & ~pad, active=nav.active & ~pad, waiting=nav.waiting & ~pad,
                      scan_left=jnp.where(pad, 0, nav.scan_left))
    for j, e in enumerate(live):
        e.slot = j
    return env.take(state, idx), nav, jax.tree.map(lambda x: x[idx], scenes)
