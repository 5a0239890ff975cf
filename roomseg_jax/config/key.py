"""One configuration key: its default, doc and allowed values, written once on its section's field.

A key is a field of a section dataclass made by :func:`key`; what the field's metadata holds (plain
data, so that ``kernels/camera.py``, which imports nothing outside kernels/, writes the same dict by
hand) is all the project knows about the key: ``doc``, ``lo`` / ``hi`` (a range, each end closed
unless ``lo_open`` / ``hi_open``), ``choices`` (the allowed strings) and ``inf`` (a float key that
may be ``inf``, with what ``inf`` means). :func:`check` applies them when a section is built, so the
command line's check before jax loads is the tree itself (``roomseg_jax.config`` imports no jax).
A float key is refused when it is not finite unless its ``inf`` says what infinity means.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any


class ConfigError(ValueError):
    """A configuration key or value that does not fit the tree (raised before any work starts)."""


def key(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
        hi_open: bool = False, choices: tuple[str, ...] | None = None, inf: str | None = None):
    """A section field: ``default``, the one-line ``doc`` (units in it) and the allowed values."""
    meta = {"doc": doc}
    for name, value in (("lo", lo), ("hi", hi), ("choices", choices), ("inf", inf)):
        if value is not None:
            meta[name] = value
    if lo_open:
        meta["lo_open"] = True
    if hi_open:
        meta["hi_open"] = True
    return dataclasses.field(default=default, metadata=meta)


def require(ok: bool, message: str) -> None:
    """A rule between fields of one section (e.g. min < max): ``ValueError(message)`` unless ``ok``."""
    if not ok:
        raise ValueError(message)


def ordered(section: Any, low: str, high: str, what: str) -> None:
    """Two keys that bound one range (e.g. door widths): ``ValueError`` unless ``low < high``."""
    lo, hi = getattr(section, low), getattr(section, high)
    require(lo < hi, f"{what}: need {low} < {high}, got {lo}, {hi}")


def span(meta: dict) -> str:
    """The allowed values of a key as text: ``in [0, 1]``, ``> 0``, ``one of ('a', 'b')`` or ``''``."""
    if "choices" in meta:
        return f"one of {tuple(meta['choices'])}"
    lo, hi = (f"{meta[end]:g}" if end in meta else None for end in ("lo", "hi"))
    if lo is not None and hi is not None:
        return f"in {'(' if meta.get('lo_open') else '['}{lo}, {hi}{')' if meta.get('hi_open') else ']'}"
    if lo is not None:
        return f"{'>' if meta.get('lo_open') else '>='} {lo}"
    if hi is not None:
        return f"{'<' if meta.get('hi_open') else '<='} {hi}"
    return ""


def _fits(x: Any, meta: dict) -> bool:
    if "choices" in meta:
        return x in meta["choices"]
    if x is None or isinstance(x, (bool, str, tuple)):
        return True       # optional keys; booleans; tuples are checked by their section's rules
    if not math.isfinite(x):
        return "inf" in meta and math.isinf(x) and x > 0
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (x <= lo if meta.get("lo_open") else x < lo):
        return False
    return hi is None or (x < hi if meta.get("hi_open") else x <= hi)


def check(section: Any) -> None:
    """Raises ``ValueError("<field> must be <span>, got <value>")`` for the first field of the section
    object outside its key's allowed values (nested sections check themselves when they are built)."""
    for f in dataclasses.fields(section):
        x = getattr(section, f.name)
        if f.metadata and not _fits(x, f.metadata):
            want = span(f.metadata) or "a finite number"
            if isinstance(x, float) and not math.isfinite(x):
                want = f"a finite number {span(f.metadata)}".rstrip()
                if "inf" in f.metadata:
                    want += f" or inf ({f.metadata['inf']})"
            raise ValueError(f"{f.name} must be {want}, got {x!r}")
