"""The key list the docs show, made from the sections' fields (README.md's "Configuration keys";
``tests/test_config.py`` checks the README against it): ``python -m roomseg_jax.config``."""

from __future__ import annotations

import dataclasses
import typing

from roomseg_jax.config.key import span
from roomseg_jax.config.tree import leaf_fields


def _default(f: dataclasses.Field) -> str:
    value = f.default
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, bool):
        return str(value).lower()
    return "null" if value is None else (repr(value) if isinstance(value, str) else str(value))


def key_table() -> str:
    """A Markdown table: key | type | default | allowed | meaning, one row per key, in tree order."""
    rows = ["| key | type | default | allowed | meaning |", "|---|---|---|---|---|"]
    for key, t, f in leaf_fields():
        args = typing.get_args(t)
        kind = " or ".join("null" if a is type(None) else a.__name__ for a in args) if args else t.__name__
        allowed = span(f.metadata).removeprefix("in ") or ("two numbers (see meaning)" if t is tuple else "")
        if "inf" in f.metadata:
            allowed += f", or inf: {f.metadata['inf']}"
        doc = f.metadata.get("doc", "").replace("|", "\\|")
        rows.append(f"| `{key}` | {kind} | `{_default(f)}` | {allowed} | {doc} |")
    return "\n".join(rows)
