"""The Ray backend: the device batches of a run become Ray tasks, on a cluster or on a local Ray.

The episodes are split exactly as the local backend splits them (``specs[i:i + batch]``, every batch
with the run's seed; at ``batch=1`` one task per episode), and each task runs its batch in a Ray
worker through the local path (``roomseg_jax.methods.run_batches``): the worker builds the
environment and the runner itself and writes its episodes with the runner's own writer into the same
folder layout, ``OUT/episode_<k>/...``. So the outputs are those of the local backend at the same
batch size, bit for bit.

Resume and retries. An episode is written atomically (``explore.run.outputs.write_episode``: a temporary
folder, then a rename) and a runner skips every episode whose outputs exist. A task whose worker dies
(killed, out of memory, node lost) is run again by Ray up to ``max_retries`` times, and the rerun
skips the episodes the dead attempt had finished, so no episode is lost or written twice; the
driver reads their metrics back from disk, so the results still hold every episode of this call.
A run whose driver was killed resumes the same way when started again with the same arguments
(Ray ends the tasks of a driver that exits). An exception raised by the code (not a dead worker) is
not retried: it cancels the tasks still pending and reaches the caller.

Cluster. ``address`` (``"auto"``, ``"HOST:6379"`` or ``"ray://HOST:10001"``) joins a running cluster,
else a local Ray is started for the run with ``num_cpus`` CPUs (default: all). A Ray already
initialised in this process is reused as it is. Every node needs the package installed (same
revision: ``pip install -e '.[ray]'``) and the output folder on a file system that all nodes share
at the same path (the driver passes the folder as an absolute path). The persistent compilation
cache follows the driver's setting: the workers use the driver's cache folder (or none).

``ray`` is imported only here, and only when a function of this module runs.
"""

from __future__ import annotations

import json
import os
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

DEFAULT_MAX_RETRIES = 3
INSTALL_HINT = "pip install -e '.[ray]'"

_REMOTE: dict = {}   # the remote task function, made at the first submit (keeps ray out of imports)
_INIT_LOCK = threading.Lock()


def require_ray():
    """The ``ray`` module; ImportError with the install command where it is missing."""
    try:
        import ray
    except ImportError as e:
        raise ImportError(f"--backend ray needs the ray package ({INSTALL_HINT}); it is not installed: {e}") from e
    return ray


def available() -> bool:
    """Whether ``ray`` can be imported."""
    try:
        require_ray()
    except ImportError:
        return False
    return True


def init(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Joins the cluster at ``address`` or starts a local Ray with ``num_cpus`` CPUs; a Ray already
    initialised in this process is reused. Returns True when this call initialised Ray (the local
    Ray started here ends with the process, or with ``ray.shutdown()``)."""
    ray = require_ray()
    if address and num_cpus is not None:
        raise ValueError("num_cpus starts a local Ray; a cluster given by address has its own CPUs")
    with _INIT_LOCK:   # runs of a sweep may start from several driver threads
        if ray.is_initialized():
            return False
        with warnings.catch_warnings():
            # Ray starts its processes with fork + exec (subprocess), which is safe with jax's threads
            warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
            if address:
                ray.init(address=address)
            else:
                ray.init(num_cpus=num_cpus, include_dashboard=False)
    return True


# ---------------------------------------------------------------------------- in the worker
def _setup_worker(cache_dir: str | None) -> None:
    """The driver's compilation-cache setting in this worker (its folder, or off), once per worker."""
    from roomseg_jax import compile_cache
    compile_cache.meter()   # counts this worker's compile time into the runners' time splits
    want = None if cache_dir is None else Path(cache_dir)
    if compile_cache.current() == want:
        return
    if want is None:
        compile_cache.enable(off=True)
    else:
        os.environ[compile_cache.ENV_OFF] = "0"   # the driver chose the cache: the worker follows it
        compile_cache.enable(want)


def _fault_once(marker: str, out: Path, specs):
    """Fault injection (tests): a progress callback that, the first time any task of the run gets
    here (``marker`` created atomically), records the episodes this attempt wrote and ends its own
    worker process at once, as a kill would."""
    from roomseg_jax.explore.run.outputs import episode_dir, episode_done
    before = {s.k for s in specs if episode_done(out, s.k)}

    def hook(episodes, steps=0):
        if not episodes:   # a rollout's steps (the runner's progress feed): only a written episode counts
            return
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        wrote = {str(s.k): os.stat(episode_dir(out, s.k)).st_ino for s in specs
                 if s.k not in before and episode_done(out, s.k)}
        os.write(fd, json.dumps(dict(pid=os.getpid(), wrote=wrote)).encode())
        os.close(fd)
        os._exit(1)
    return hook


def _batch_task(scenes, infos, specs, config, out, seed, method, precompile, env, cache_dir, fault_marker):
    """One device batch in a worker, through the local path; returns (results, time split)."""
    _setup_worker(cache_dir)
    from roomseg_jax.methods import run_batches
    out = Path(out)
    progress = _fault_once(fault_marker, out, specs) if fault_marker else None
    results, splits = run_batches(scenes, infos, specs, config, out, len(specs), seed, progress=progress,
                                  env=env, method=method, precompile=precompile)
    return results, splits[0]


def _remote():
    with _INIT_LOCK:
        if "task" not in _REMOTE:
            _REMOTE["task"] = require_ray().remote(_batch_task)
        return _REMOTE["task"]


# ---------------------------------------------------------------------------- in the driver
@dataclass
class Job:
    """The tasks of one run folder: ``chunks[c]`` is the list of specs of task ``refs[c]``."""
    out: Path
    chunks: list
    refs: list
    done_before: set
    t0: float = field(default_factory=time.perf_counter)
    t_end: float | None = None

    @property
    def wall_s(self) -> float:
        """Seconds from the submission to the end of its last task."""
        return (self.t_end or time.perf_counter()) - self.t0


def submit(scenes, infos, specs, config, out, batch: int, seed: int, env=None, method: str = "ours",
           precompile: bool = False, max_retries: int = DEFAULT_MAX_RETRIES, task_options: dict | None = None,
           _fault_marker: str | None = None) -> Job:
    """Submits the device batches of one run (Ray must be initialised: :func:`init`) and returns at
    once; :func:`collect` waits for them. ``task_options``: Ray options of each task (e.g.
    ``{"num_cpus": 2}`` or ``{"num_gpus": 1}``; default one CPU). ``_fault_marker``: fault
    injection for tests (:func:`_fault_once`)."""
    from roomseg_jax import compile_cache
    from roomseg_jax.explore.run.outputs import episode_done
    from roomseg_jax.methods import METHODS
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if batch < 1:
        raise ValueError(f"batch must be at least 1, got {batch}")
    ray = require_ray()
    if not ray.is_initialized():
        raise RuntimeError("Ray is not initialised: call roomseg_jax.backends.ray_backend.init() first")
    t0 = time.perf_counter()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    specs = list(specs)
    done_before = {s.k for s in specs if episode_done(out, s.k)}
    cache = compile_cache.current()
    cache = None if cache is None else str(cache)
    scenes_ref, infos_ref = ray.put(scenes), ray.put(list(infos))
    env_ref = None if env is None else ray.put(env)
    opts = dict(max_retries=max_retries, **(task_options or {}))
    chunks, refs = [], []
    for i in range(0, len(specs), batch):
        chunk = specs[i:i + batch]
        task = _remote().options(name=f"roomseg {out.name} batch {i // batch}", **opts)
        # every batch with the run's seed, as methods.run_batches does (an episode's noise comes from
        # the seed and its index, so the split into batches changes no episode)
        refs.append(task.remote(scenes_ref, infos_ref, chunk, config, str(out), seed, method, precompile,
                                env_ref, cache, _fault_marker))
        chunks.append(chunk)
    return Job(out=out, chunks=chunks, refs=refs, done_before=done_before, t0=t0)


def collect(jobs: list[Job], progress=None) -> list[tuple[list, list]]:
    """Waits for every task of ``jobs`` (in any order) and returns, per job, (results, time splits)
    as ``methods.run_batches`` does: the splits in batch order, the results batch by batch.
    ``progress(n)``: called with the number of episodes of each task as it ends. An exception in a
    task cancels the pending ones and is raised here."""
    from roomseg_jax.explore.run.outputs import episode_dir, episode_done
    ray = require_ray()
    where = {ref: (j, c) for j, job in enumerate(jobs) for c, ref in enumerate(job.refs)}
    got = [[None] * len(job.refs) for job in jobs]
    left = [len(job.refs) for job in jobs]
    for j, job in enumerate(jobs):
        if not job.refs:
            job.t_end = time.perf_counter()
    pending = list(where)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                j, c = where[ref]
                job = jobs[j]
                results, split = ray.get(ref)
                # episodes a dead attempt of this task wrote before it died: the retry skipped them
                seen = {r.get("episode") for r in results}
                for s in job.chunks[c]:
                    if s.k not in seen and s.k not in job.done_before and episode_done(job.out, s.k):
                        results.append(json.loads((episode_dir(job.out, s.k) / "metrics.json").read_text()))
                got[j][c] = (results, split)
                left[j] -= 1
                if not left[j]:
                    job.t_end = time.perf_counter()
                if progress:
                    progress(len(results))
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise
    return [([r for res, _ in g for r in res], [s for _, s in g]) for g in got]


def run_batches(scenes, infos, specs, config, out, batch: int, seed: int, progress=None, env=None,
                method: str = "ours", precompile: bool = False, *, address: str | None = None,
                num_cpus: int | None = None, max_retries: int = DEFAULT_MAX_RETRIES,
                task_options: dict | None = None, _fault_marker: str | None = None):
    """``methods.run_batches`` on Ray: one task per device batch (per episode at ``batch=1``), on the
    cluster at ``address`` or a local Ray with ``num_cpus`` CPUs (see :func:`init`); returns
    (results, time splits)."""
    init(address, num_cpus)
    job = submit(scenes, infos, specs, config, out, batch, seed, env=env, method=method, precompile=precompile,
                 max_retries=max_retries, task_options=task_options, _fault_marker=_fault_marker)
    return collect([job], progress)[0]
