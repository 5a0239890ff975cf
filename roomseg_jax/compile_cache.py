"""The persistent XLA compilation cache, and a meter of the time spent compiling.

``cli.main`` calls :func:`enable` for the commands that compute (``cli.CACHED``: run, demo, render,
detector-eval) before their first device call: compiled
programs are then written to (and read back from) a folder on disk, so a second run with the same map
size and configuration loads its programs instead of compiling them again. The folder is
:func:`default_dir`: ``$ROOMSEG_CACHE_DIR``, else ``$XDG_CACHE_HOME/roomseg-jax/xla``, else
``~/.cache/roomseg-jax/xla``. ``ROOMSEG_NO_CACHE=1`` (or ``--no-cache``) turns it off. The cache uses
jax's own options (``jax_compilation_cache_dir``; a minimum compile time of 0 and no entry-size floor,
so the many small kernels are kept too, not only the programs that take over a second). Delete the
folder to clear it; it is not pruned. Under pytest ``tests/conftest.py`` sets ``ROOMSEG_NO_CACHE=1``
and a scratch ``ROOMSEG_CACHE_DIR``.

Order of calls (jax 0.10): the jax cache is a process-wide setting that jax opens lazily at the
first compile after a folder is set. Programs compiled before :func:`enable` stay uncached (they are
in memory already, and later compiles are cached), and once jax has opened a folder, a new folder or
turning it off takes effect only through ``compilation_cache.reset_cache()``, which :func:`enable`
calls whenever the setting changes. Results do not depend on the cache: a cached program is the same
executable as a freshly compiled one.

:func:`meter` counts compile time from jax's own monitoring events (tracing, lowering to MLIR, XLA
compile or loading from the cache; nested spans counted once) and the cache hits.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

ENV_DIR = "ROOMSEG_CACHE_DIR"
ENV_OFF = "ROOMSEG_NO_CACHE"

_state: dict = {"path": None}   # the folder this module last gave jax (None: off)


def default_dir() -> Path:
    """Where the cache lives: ``$ROOMSEG_CACHE_DIR``, else ``$XDG_CACHE_HOME/roomseg-jax/xla``, else
    ``~/.cache/roomseg-jax/xla``."""
    if os.environ.get(ENV_DIR):
        return Path(os.environ[ENV_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "roomseg-jax" / "xla"


def disabled_by_env() -> bool:
    """Whether ``ROOMSEG_NO_CACHE`` asks for no cache (any value but empty, 0, false, no, off)."""
    return os.environ.get(ENV_OFF, "").strip().lower() not in ("", "0", "false", "no", "off")


def enable(path: str | os.PathLike | None = None, *, off: bool = False) -> Path | None:
    """Turns the persistent compilation cache on in ``path`` (default :func:`default_dir`) and
    returns the folder; returns None, with the cache turned off, where ``off`` or ``ROOMSEG_NO_CACHE``
    say so. Call it before the first compile; calling it again with another folder (or off) switches
    the process over. A folder that cannot be created turns the cache off (with a warning)."""
    import jax
    target = None
    if not (off or disabled_by_env()):
        target = Path(path).expanduser() if path is not None else default_dir()
        try:
            target.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            import warnings
            warnings.warn(f"roomseg: compilation cache off ({target}: {e})", stacklevel=2)
            target = None
    if target is not None:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)   # no size floor, no override
    previous = _state["path"]
    jax.config.update("jax_compilation_cache_dir", None if target is None else str(target))
    if target != previous:
        # jax opens the folder once, at the first compile after one is set: switch it explicitly
        from jax.experimental.compilation_cache import compilation_cache as cc
        cc.reset_cache()
    _state["path"] = target
    return target


def current() -> Path | None:
    """The folder :func:`enable` last turned on (None: off)."""
    return _state["path"]


# ---------------------------------------------------------------------------- compile-time meter
_COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/jaxpr_to_mlir_module_duration",
                   "/jax/core/compile/backend_compile_duration")
_BACKEND = "/jax/core/compile/backend_compile_duration"


class CompileMeter:
    """Seconds spent compiling (the union of jax's trace / lower / compile spans, so that a jit
    traced inside another counts once) and the programs compiled or loaded, since it was installed.
    One per process (:func:`meter`); :meth:`snapshot` and :meth:`since` give the difference over a
    stretch of work."""

    def __init__(self, listen: bool = True):
        self._lock = threading.Lock()
        self._spans: list[tuple[float, float]] = []
        self.programs = 0         # XLA compiles or cache loads (backend_compile events)
        self.hits = 0             # of those, loaded from the persistent cache
        self.written = 0          # entries written to the persistent cache
        if listen:                # (listen=False: fed by hand, tests)
            import jax.monitoring as mon
            mon.register_event_time_span_listener(self._span)
            mon.register_event_listener(self._event)

    def _span(self, event: str, start: float, end: float, **_):
        if event not in _COMPILE_EVENTS:
            return
        with self._lock:
            if event == _BACKEND:
                self.programs += 1
            self._spans.append((start, end))

    def _event(self, event: str, **_):
        if event == "/jax/compilation_cache/cache_hits":
            with self._lock:
                self.hits += 1
        elif event == "/jax/compilation_cache/cache_misses":
            with self._lock:
                self.written += 1

    def seconds(self) -> float:
        """Total compile seconds so far: the length of the union of the spans (an outer span is
        reported after the spans nested in it, and may start before them)."""
        with self._lock:
            spans = sorted(self._spans)
        total, end = 0.0, float("-inf")
        for s, e in spans:
            if e > end:
                total += e - max(s, end)
                end = e
        return total

    def snapshot(self) -> dict:
        return dict(seconds=self.seconds(), programs=self.programs, hits=self.hits, written=self.written)

    def since(self, snap: dict) -> dict:
        """{seconds, programs, hits, written} of the work since ``snap``."""
        now = self.snapshot()
        return {k: now[k] - snap[k] for k in ("seconds", "programs", "hits", "written")}


_METER: list[CompileMeter] = []


def meter() -> CompileMeter:
    """The process's compile meter, installed at the first call (compiles before it are not counted)."""
    if not _METER:
        _METER.append(CompileMeter())
    return _METER[0]


def describe(stats: dict, cache_on: bool | None = None) -> str:
    """'cache hit' / 'cache miss' / 'cache off' / 'partly cached: H of N loaded' for a
    :meth:`CompileMeter.since` result."""
    cache_on = current() is not None if cache_on is None else cache_on
    n, h = stats["programs"], stats["hits"]
    if not cache_on:
        return "cache off"
    if n == 0:
        return "nothing compiled"
    if h == n:
        return f"cache hit, {n} programs loaded"
    if h == 0:
        return f"cache miss, {n} programs compiled"
    return f"partly cached: {h} of {n} programs loaded"


def compile_line(stats: dict, wall_s: float) -> str:
    """``compile X s (cache hit|miss ...), run Y s`` (run = wall time less compile time)."""
    return (f"compile {stats['seconds']:.1f} s ({describe(stats)}), "
            f"run {max(wall_s - stats['seconds'], 0.0):.1f} s")
