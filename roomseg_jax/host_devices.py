"""A CPU split into host devices, so that the batch runner shards its batch over the cores.

On the CPU jax shows one device, and one device runs the rollout's per-agent loops (the planner's
``lax.map`` over the batch, the renderer's frames) on one core at a time. XLA's
``--xla_force_host_platform_device_count=N`` shows N CPU devices instead; the runner then splits its
batch over them (``explore.run.sharding``), each device's slice on its own core, with the same episodes
bit for bit. The command line (``roomseg``) and the experiment scripts call :func:`configure` before
jax starts its backend; a library user importing the kernels gets jax's default.

``ROOMSEG_HOST_DEVICES``: N devices, 1 (or 0) to leave jax's single CPU device alone; unset:
:data:`DEFAULT` (two, the count measured: BENCHMARKS.md, DECISIONS 8.18), at most the usable cores.
A count the user's ``XLA_FLAGS`` already sets, an accelerator install and ``JAX_PLATFORMS`` other than
``cpu`` are left as they are. Batches of one episode use one device (``BatchRunner``).
"""

from __future__ import annotations

import os
import re
import sys

ENV = "ROOMSEG_HOST_DEVICES"
FLAG = "--xla_force_host_platform_device_count"
DEFAULT = 2


def _backend_started() -> bool:
    """Whether jax has already made its backends (a flag set now would not be read)."""
    if "jax" not in sys.modules:
        return False
    from jax._src import xla_bridge
    return bool(getattr(xla_bridge, "_backends", None))


def wanted(environ=os.environ, cores: int | None = None) -> int:
    """The host device count :func:`configure` would set (1: none set)."""
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    raw = environ.get(ENV, "").strip()
    if raw:
        if not raw.isdigit():
            raise ValueError(f"{ENV} must be a whole number of host devices (1 or 0: no split), got {raw!r}")
        return max(int(raw), 1)
    return max(1, min(DEFAULT, cores))


def cpu_device_count() -> int | None:
    """The local devices jax will see, where that is known without importing it: an install with no
    accelerator plugin (no ``jax-cuda*`` / ``jax-rocm*`` / ``libtpu`` package) and ``JAX_PLATFORMS``
    unset or "cpu" runs on the CPU, with ``--xla_force_host_platform_device_count`` devices (1 when
    ``XLA_FLAGS`` does not set it). None otherwise: jax decides."""
    import importlib.metadata
    if os.environ.get("JAX_PLATFORMS", "").strip().lower() not in ("", "cpu"):
        return None
    for dist in importlib.metadata.distributions():
        name = (dist.metadata["Name"] or "").lower().replace("_", "-")
        if name.startswith(("jax-cuda", "jax-rocm", "libtpu", "jax-tpu")):
            return None
    found = re.findall(rf"{FLAG}=(\d+)", os.environ.get("XLA_FLAGS", ""))
    return int(found[-1]) if found else 1


def configure() -> int:
    """Adds ``--xla_force_host_platform_device_count`` to ``XLA_FLAGS`` for a CPU run when nothing set
    it and jax's backend has not started yet; returns the device count jax will then see from the
    flag (1 when it adds none: the count is the user's, jax's, or an accelerator's)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if re.search(rf"{FLAG}=\d+", flags) or cpu_device_count() is None or _backend_started():
        return 1
    n = wanted()
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} {FLAG}={n}".strip()
    return n
