"""The environment variables the project reads, checked at the command-line boundary (issue 39).

Why a module: each variable was read where it is used, so a bad value surfaced late, as an internal
error (``ROOMSEG_HOST_DEVICES=two``) or as a native abort of XLA with a long dump (a malformed
``XLA_FLAGS``, ``JAX_PLATFORMS=cuda`` without a GPU). :func:`check` runs before any command imports
jax; a bad value raises ``usage.UsageError`` naming the variable, its value and what was
expected. Standard library only.

What jax alone can judge (an XLA flag name it knows, a backend that starts) is asked of a child
process (:func:`_probe_jax`, about a second) only when ``XLA_FLAGS`` holds a flag the project does not
set itself or ``JAX_PLATFORMS`` names a platform other than ``cpu``: the child's abort becomes one line.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

from roomseg_jax.usage import UsageError, fail

# name -> (what it holds, the rule's kind). "count": a whole number; "positive": >= 1; "flag": empty,
# 0/1, true/false, yes/no, on/off;
# "path": a folder path (not a file).
VARIABLES = {
    "ROOMSEG_HOST_DEVICES": ("host CPU devices jax shows (1 or 0: no split)", "count"),
    "ROOMSEG_MAX_PIXELS": ("the map size cap in pixels", "positive"),
    "ROOMSEG_NO_CACHE": ("1 turns the compilation cache off", "flag"),
    "ROOMSEG_TRACEBACK": ("1 raises internal errors instead of the one-line report", "flag"),
    "ROOMSEG_CACHE_DIR": ("the compilation cache folder", "path"),
}
# read and checked where they are used: ROOMSEG_DETECTOR_WEIGHTS (commands._validate.detector_weights,
# sha256 against its manifest), ROOMSEG_DATA (shared_data: tests and experiments), ROOMSEG_BENCH_*
# (the benchmark table)
FLAG_WORDS = ("", "0", "1", "false", "true", "no", "yes", "off", "on")
JAX_PLATFORMS = ("cpu", "cuda", "gpu", "rocm", "tpu", "metal")
# an XLA flag as XLA_FLAGS must write it: --name or --name=value (anything else is read as a file name)
XLA_FLAG = re.compile(r"--[A-Za-z0-9_]+(=\S*)?")
OWN_FLAGS = ("--xla_force_host_platform_device_count",)   # set by host_devices: known to XLA
PROBE_TIMEOUT_S = 120


def _value(name: str, environ) -> str | None:
    raw = environ.get(name)
    return None if raw is None else raw.strip()


def check_roomseg(environ=os.environ) -> None:
    """Every ``ROOMSEG_*`` variable of :data:`VARIABLES` that is set: of its kind."""
    for name, (what, kind) in VARIABLES.items():
        raw = _value(name, environ)
        if not raw:            # unset or empty: the default (as each reader takes it)
            continue
        shown = repr(environ[name][:80])
        if kind == "count" and not raw.isdigit():
            fail(name, shown, f"expected a whole number ({what})")
        if kind == "positive" and not (raw.isdigit() and int(raw) >= 1):
            fail(name, shown, f"expected a positive integer ({what})")
        if kind == "flag" and raw.lower() not in FLAG_WORDS:
            fail(name, shown, f"expected 0 or 1 ({what})")
    cache = _value("ROOMSEG_CACHE_DIR", environ)
    if cache and os.path.exists(os.path.expanduser(cache)) and not os.path.isdir(os.path.expanduser(cache)):
        fail("ROOMSEG_CACHE_DIR", repr(cache[:80]), "is a file, expected a folder (the compilation cache)")


def foreign_xla_flags(environ=os.environ) -> list[str]:
    """The flags of ``XLA_FLAGS`` (checked for form) other than the ones the project sets."""
    flags = environ.get("XLA_FLAGS", "").split()
    for token in flags:
        if not XLA_FLAG.fullmatch(token):
            fail("XLA_FLAGS", repr(token[:80]), "expected flags of the form --name or --name=value "
                                                "(XLA reads anything else as a file name and aborts)")
    for token in flags:
        name, _, value = token.partition("=")
        if name in OWN_FLAGS and not value.isdigit():
            fail("XLA_FLAGS", repr(token[:80]), "expected a whole number of host devices after '='")
    return [t for t in flags if t.split("=", 1)[0] not in OWN_FLAGS]


def platforms(environ=os.environ) -> list[str]:
    """The platforms ``JAX_PLATFORMS`` names (checked against the ones jax knows)."""
    raw = _value("JAX_PLATFORMS", environ) or ""
    names = [p.strip().lower() for p in raw.split(",") if p.strip()]
    for name in names:
        if name not in JAX_PLATFORMS:
            fail("JAX_PLATFORMS", repr(raw[:80]), f"unknown platform {name!r}; expected one of "
                                                   f"{', '.join(JAX_PLATFORMS)} (comma-separated), or unset")
    return names


def _installed(prefix: str) -> bool:
    import importlib.metadata
    return any((d.metadata["Name"] or "").lower().replace("_", "-").startswith(prefix)
               for d in importlib.metadata.distributions())


def _probe_jax(environ) -> str | None:
    """Starts jax's backend in a child process under ``environ``; None when it starts, else the
    reason in one line (XLA's fatal line, or the exception's last line)."""
    code = "import jax; jax.devices()"
    try:
        done = subprocess.run([sys.executable, "-c", code], env=dict(environ), capture_output=True,
                              text=True, timeout=PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return f"jax did not start within {PROBE_TIMEOUT_S} s"
    if done.returncode == 0:
        return None
    lines = [ln.strip() for ln in done.stderr.splitlines() if ln.strip()]
    fatal = [ln for ln in lines if re.match(r"^[FE]\d{4} ", ln)]
    reason = re.sub(r"^[FE]\d{4} [\d:.]+\s+\d+ \S+\] ", "", fatal[0]) if fatal else (lines[-1] if lines else
                                                                                   f"exit code {done.returncode}")
    return reason[:300]


def check(environ=os.environ, jax: bool = True) -> None:
    """All of the above; ``jax``: the command starts jax, so its variables are checked too (with the
    child-process probe where only jax can judge them)."""
    check_roomseg(environ)
    if not jax:
        return
    foreign, names = foreign_xla_flags(environ), platforms(environ)
    if not foreign and all(n == "cpu" for n in names):
        return
    if {"cuda", "gpu"} & set(names) and not _installed("jax-cuda"):
        fail("JAX_PLATFORMS", repr(environ.get("JAX_PLATFORMS")), "no jax CUDA plugin is installed "
             "(pip install -e '.[cuda]' on a machine with a GPU); unset it or use cpu")
    from roomseg_jax.host_devices import _backend_started
    if _backend_started():     # this process's jax already started under these variables
        return
    reason = _probe_jax(environ)
    if reason is None:
        return
    if names and not all(n == "cpu" for n in names):
        raise UsageError(f"JAX_PLATFORMS {environ.get('JAX_PLATFORMS')!r}: jax cannot start that backend "
                         f"here ({reason}); unset it (jax picks what is installed) or use cpu")
    raise UsageError(f"XLA_FLAGS {' '.join(foreign)[:200]!r}: XLA refuses it ({reason})")


def refusal(prog: str, environ=os.environ) -> str | None:
    """For the experiment scripts (which start jax themselves): the error line ``<prog>: error: ...``
    of :func:`check`, or None."""
    from roomseg_jax.usage import one_line
    try:
        check(environ)
    except UsageError as e:
        return f"{prog}: error: {one_line(e)}"
    return None
