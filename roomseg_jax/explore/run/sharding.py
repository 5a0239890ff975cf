"""The batch axis over the local JAX devices: a 1-D mesh, placement, and the rollout run per device.

``runner.devices`` (0: every local device, at most one per episode; 1: none of this) picks the device
count (``roomseg_jax.host_devices`` splits a CPU into two host devices for the command line). With
more than one device the batch runner

- pads its device batch up to a multiple of the device count with held-still copies (the padding
  ``slots.take_slots`` already uses when it compacts: not live, no steps, no noise drawn), so that
  every device holds the same number of slots; compaction sizes are rounded up the same way;
- keeps the environment state, the navigation state and the scenes on
  ``NamedSharding(mesh, P("batch"))`` (:func:`place`);
- runs the navigation rollout under ``jax.shard_map`` (:func:`shard_rollout`): each device runs the
  whole ``lax.while_loop`` on its own slice of the batch, and the loop's condition (``min_waiting``
  waiting agents, any agent busy) is summed over the mesh axis (``lax.psum``, ``make_rollout(...,
  axis_name=AXIS)``), so every device takes the same number of steps as one device would.

Why ``shard_map`` and not jit's sharding propagation: the rollout is a loop over agents in two places
(``lax.map`` over the batch in the planner's ``replan_b``, ``lax.map`` / ``fori_loop`` with dynamic
slices in ``sim.env._sense``); a sequential loop over a sharded axis cannot be partitioned, so the
partitioner gathers the batch onto every device. Under ``shard_map`` those loops run over the local
slice only and the one collective per step is the two-integer ``psum``.

Why padding and not "replicate when not divisible": a replicated batch would run the whole rollout
on every device (no gain) or need a second, unsharded program; the held-still pad costs at most
``devices - 1`` idle slots and keeps one program per batch size. Results are bit for bit those of one
device: an agent's step depends neither on its slot nor on the batch size (``env.batch_invariant``,
the property compaction already relies on; ``tests/test_batch_invariance.py``), and the psum'd
condition is integer arithmetic (``tests/test_sharding.py``).

The wavefront / distance calls of the ready episodes and the host work are not sharded (they run on
the default device, as before).
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

AXIS = "batch"


def device_count(requested: int = 0) -> int:
    """The number of local devices a run with ``runner.devices = requested`` uses (0: all of them).
    Raises ValueError when more are asked for than jax sees."""
    have = jax.local_device_count()
    if requested < 0:
        raise ValueError(f"runner.devices must be >= 0 (0: all local devices), got {requested}")
    if requested > have:
        raise ValueError(f"runner.devices={requested}, but jax sees {have} local device(s) "
                         f"({jax.default_backend()}); use 0 for all of them")
    return requested or have


def batch_mesh(devices: int | Sequence[Any] | None = None) -> Mesh:
    """A 1-D mesh (axis ``"batch"``) over the local devices: all of them (``None`` or 0), the first
    ``devices`` (an int), or the given device objects."""
    if devices is None or isinstance(devices, (int, np.integer)):
        devices = jax.local_devices()[:device_count(int(devices or 0))]
    return Mesh(np.asarray(list(devices)), (AXIS,))


def runner_mesh(requested: int, episodes: int | None = None) -> Mesh | None:
    """The runner's mesh for ``runner.devices = requested``; None where only one device is used.
    With ``requested = 0`` (all devices) a batch of ``episodes`` uses at most that many: one episode
    runs unpadded on one device (a count asked for is used as asked)."""
    n = device_count(requested)
    if requested == 0 and episodes is not None:
        n = max(1, min(n, int(episodes)))
    return batch_mesh(n) if n > 1 else None


def round_up(n: int, multiple: int) -> int:
    """``n`` rounded up to a multiple of ``multiple`` (a device batch every device can share)."""
    return -(-int(n) // int(multiple)) * int(multiple)


def device_sizes(sizes: Iterable[int], n_devices: int) -> list[int]:
    """Batch sizes rounded up to multiples of the device count, without repeats, largest first."""
    return sorted({round_up(s, n_devices) for s in sizes}, reverse=True)


def leaf_sharding(x, mesh: Mesh) -> NamedSharding:
    """``P("batch")`` for an array whose leading axis divides over the mesh, else replicated
    (scalars; a leading axis that does not divide, which the runner never makes: it pads)."""
    shape = np.shape(x)
    if len(shape) >= 1 and shape[0] % mesh.size == 0:
        return NamedSharding(mesh, P(AXIS))
    return NamedSharding(mesh, P())


def place(tree, mesh: Mesh):
    """``tree`` with every leaf that has a leading batch axis on ``NamedSharding(mesh, P("batch"))``
    (others replicated); a leaf already placed so is not copied."""
    return jax.device_put(tree, jax.tree.map(lambda x: leaf_sharding(x, mesh), tree))


_SHARDED: dict = {}   # (rollout, mesh) -> the per-device rollout: one compile per batch size, shared by runners


def shard_rollout(rollout: Callable, mesh: Mesh) -> Callable:
    """``rollout(env_state, nav, scenes, min_waiting) -> (env_state, nav, trace)`` (from
    ``navigate.make_rollout(..., axis_name=AXIS)``) run per device on its slice of the batch.

    Every leaf of the state, navigation state and scenes has the batch as its leading axis (its size
    a multiple of the device count); the trace's ``poses`` / ``actions`` [T, B, ...] are split on
    their second axis, its views on the first, and ``n_steps`` is the same on every device. The call
    takes over ``env_state`` and ``nav`` (donated)."""

    def out_specs(nav):
        trace = dict(poses=P(None, AXIS), actions=P(None, AXIS), n_steps=P(), **{k: P(AXIS) for k in nav.views})
        return (P(AXIS), P(AXIS), trace)

    if (rollout, mesh) in _SHARDED:
        return _SHARDED[rollout, mesh]
    compiled: dict = {}

    def run(env_state, nav, scenes, min_waiting):
        key = tuple(sorted(nav.views))
        if key not in compiled:
            # check_vma=False: the loop's carry starts unvarying (zeros) and becomes per-device;
            # n_steps is the same everywhere because the loop condition is psum'd
            compiled[key] = jax.jit(jax.shard_map(rollout, mesh=mesh, in_specs=(P(AXIS), P(AXIS), P(AXIS), P()),
                                                  out_specs=out_specs(nav), check_vma=False),
                                    donate_argnums=(0, 1))   # as the runner's rollout: maps updated in place
        env_state, nav, scenes = place((env_state, nav, scenes), mesh)
        return compiled[key](env_state, nav, scenes, min_waiting)

    _SHARDED[rollout, mesh] = run
    return run
