"""Where the episodes of a run execute: ``local`` (this process, batch after batch) or ``ray`` (one
Ray task per device batch, on a cluster or a local Ray).

:func:`run_episodes` takes the arguments of ``roomseg_jax.methods.run_batches`` and returns what it
returns, (results, time splits); both backends write the same folder layout (``OUT/episode_<k>/``)
with the runner's own writer, skip the episodes already written (resume) and, at the same batch size,
give the same outputs bit for bit. ``ray`` is imported only for ``backend="ray"``.
"""

from __future__ import annotations

BACKENDS = ("local", "ray")


def check_backend(backend: str, address: str | None = None, num_cpus: int | None = None) -> None:
    """ValueError for a backend choice that cannot run (unknown name, Ray options without ``ray``,
    ``ray`` not installed, both a cluster and a local CPU count), raised before any work starts."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "local":
        if address is not None or num_cpus is not None:
            raise ValueError("--address / --ray-cpus apply to --backend ray only")
        return
    if address is not None and num_cpus is not None:
        raise ValueError("--ray-cpus starts a local Ray for the run; it does not apply with --address "
                         "(the cluster has its own CPUs)")
    if num_cpus is not None and num_cpus < 1:
        raise ValueError(f"--ray-cpus must be at least 1, got {num_cpus}")
    from roomseg_jax.backends import ray_backend
    try:
        ray_backend.require_ray()
    except ImportError as e:
        raise ValueError(str(e)) from None


def run_episodes(backend: str, scenes, infos, specs, config, out, batch: int, seed: int, progress=None,
                 env=None, method: str = "ours", precompile: bool = False, *, address: str | None = None,
                 num_cpus: int | None = None, max_retries: int | None = None):
    """``specs`` run in device batches of at most ``batch`` episodes on ``backend``; returns
    (results, time splits) as ``methods.run_batches``.

    ``address`` / ``num_cpus`` / ``max_retries``: Ray only (``ray_backend.run_batches``): the cluster
    to join, or the CPUs of a local Ray started for the run, and how often a task whose worker died
    is run again."""
    check_backend(backend, address, num_cpus)
    if backend == "local":
        if max_retries is not None:
            raise ValueError("max_retries applies to the ray backend only")
        from roomseg_jax.methods import run_batches   # this process, batch after batch
        return run_batches(scenes, infos, specs, config, out, batch, seed, progress=progress, env=env,
                           method=method, precompile=precompile)
    from roomseg_jax.backends import ray_backend
    retries = ray_backend.DEFAULT_MAX_RETRIES if max_retries is None else max_retries
    return ray_backend.run_batches(scenes, infos, specs, config, out, batch, seed, progress=progress, env=env,
                                   method=method, precompile=precompile, address=address, num_cpus=num_cpus,
                                   max_retries=retries)


def compile_stats(splits: list) -> dict:
    """{seconds, programs, hits, written} summed over the time splits of a run: the compile figures
    of the ray backend, whose compiles happen in the workers (their seconds add up across workers
    that ran at the same time)."""
    keys = ("seconds", "programs", "hits", "written")
    return {k: sum(s.get("compile", {}).get(k, 0) for s in splits) for k in keys}
