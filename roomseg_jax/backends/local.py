"""The local backend: every device batch runs in this process, one after another (today's path,
``roomseg_jax.methods.run_batches``)."""

from __future__ import annotations

from roomseg_jax.explore.config import Config


def run_batches(scenes, infos, specs, config: Config, out, batch: int, seed: int, progress=None, env=None,
                method: str = "ours", precompile: bool = False):
    """``roomseg_jax.methods.run_batches``: (results, time splits) of ``specs`` run in device batches
    of at most ``batch`` episodes in this process."""
    from roomseg_jax.methods import run_batches as _run
    return _run(scenes, infos, specs, config, out, batch, seed, progress=progress, env=env, method=method,
                precompile=precompile)
