"""Configuration values and files as the user writes them: ``--set KEY=VALUE`` (a YAML scalar),
``--config FILE.yaml`` (nested or dotted keys, or a run's ``config.json``), and the one conversion
of a given value to its field's type."""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any

from roomseg_jax.config.key import ConfigError

_WANT = {bool: "true or false", int: "an integer", float: "a number", str: "a string", tuple: "a list"}


def convert(value: Any, t: Any, key: str) -> Any:
    """``value`` (from YAML, JSON or code) as the field type ``t`` (bool, int, float, str, tuple, or
    ``X | None``); a :class:`ConfigError` naming ``key`` otherwise. Other types pass through."""
    args = typing.get_args(t)
    if args and type(None) in args:
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null", "")):
            return None
        t = next(a for a in args if a is not type(None))
    base = typing.get_origin(t) or t
    if base is bool:
        if isinstance(value, bool):
            return value
    elif base is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
    elif base is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif base is str:
        if isinstance(value, str):
            return value
    elif base is tuple:
        if isinstance(value, (list, tuple)):
            return tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value)
    else:
        return value
    raise ConfigError(f"config key {key}: expected {_WANT[base]}, got {value!r}")


def parse_value(raw: str) -> Any:
    """A value given as text (the VALUE of ``--set KEY=VALUE``) read as a YAML scalar
    (``5`` -> 5, ``true`` -> True, ``[1, 2]`` -> [1, 2], ``.inf`` -> inf); blank text, or text that
    is not YAML, stays the string. The key's type is checked when the tree is built."""
    import yaml
    try:
        return yaml.safe_load(raw) if raw.strip() else raw
    except yaml.YAMLError:
        return raw


def parse_assignment(text: str) -> tuple[str, Any]:
    """'KEY=VALUE' -> (dotted key, value read as a YAML scalar); the key is checked against the tree."""
    from roomseg_jax.config.tree import resolve_key
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"expected KEY=VALUE (e.g. frontier.eps_cells=5), got {text!r}")
    return ".".join(resolve_key(key)), parse_value(raw)


def load_file(path: str | Path) -> dict[str, Any]:
    """{dotted key: value} of a YAML (or JSON) configuration file, nested or dotted, or a run's
    ``config.json`` (its ``config`` entry); each key is checked against the tree."""
    import yaml

    from roomseg_jax.config.tree import resolve_key, sections
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--config {path}: no such file")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        where = getattr(e, "problem_mark", None)
        line = f" (line {where.line + 1})" if where is not None else ""
        raise ConfigError(f"--config {path}: not valid YAML{line}") from e
    if isinstance(data, dict) and isinstance(data.get("config"), dict) and "versions" in data:
        data = data["config"]
        data = data.get("tree", data)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"--config {path}: expected a mapping of config keys, got {type(data).__name__}")
    known = set(sections())
    flat: dict[str, Any] = {}

    def walk(d, prefix):
        for k, v in d.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict) and key in known:
                walk(v, key + ".")
            else:
                flat[key] = v
    walk(data, "")
    for key in flat:
        resolve_key(key)
    return flat
