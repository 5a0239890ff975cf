"""The one configuration tree of a run: ``Config(env, nav, frontier, policy, doors, evidence, passages,
runner)``, its dotted keys and their resolution.

Values that follow from others are computed from the one place they are set: the forward step in
cells (``env.forward_m``), the scan length (``env.turn_deg``), the door evidence's range
(``env.sensor_range_m``), the cell size (``sim.grid.CELL_M``).

Dotted keys address the leaves (``frontier.eps_cells``, ``env.camera.width``); a bare leaf name is
accepted where exactly one section has it (``eps_cells``). An unknown or ambiguous key is a
:class:`ConfigError` naming the closest valid keys; a key renamed or removed (:data:`RENAMED`,
:data:`REMOVED`) one naming its successor. ``config.json`` of a run records ``Config.to_dict()``,
which ``Config.from_dict`` reads back.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from typing import Any, Mapping

from roomseg_jax.config.doors import DoorParams
from roomseg_jax.config.env import EnvParams
from roomseg_jax.config.evidence import EvidenceParams
from roomseg_jax.config.frontier import FrontierParams
from roomseg_jax.config.key import ConfigError, check
from roomseg_jax.config.nav import NavParams
from roomseg_jax.config.passages import PassageParams
from roomseg_jax.config.policy import PolicyParams
from roomseg_jax.config.runner import RunnerParams
from roomseg_jax.config.text import convert
from roomseg_jax.sim.grid import CELL_M

# old key -> its successor (issue 38: one name per concept across sections)
RENAMED = {
    "nav.window_cells": "nav.plan_window_cells",
    "nav.inflate_cells": "nav.plan_inflate_cells",
    "frontier.inflate_cells": "frontier.wave_inflate_cells",
    "passages.window_cells": "passages.axis_window_cells",
    "doors.min_width_m": "doors.min_door_width_m",
    "doors.max_width_m": "doors.max_door_width_m",
    "passages.min_width_m": "passages.min_passage_width_m",
    "passages.max_width_m": "passages.max_passage_width_m",
}
# old key -> why it went
REMOVED = {"doors.vision_min_points": "it was read nowhere (a projected door point counts from 1)"}


@dataclasses.dataclass(frozen=True)
class Config:
    """The whole tree; ``Config()`` is the paper's method with this project's defaults."""

    env: EnvParams = EnvParams()
    nav: NavParams = NavParams()
    frontier: FrontierParams = FrontierParams()
    policy: PolicyParams = PolicyParams()
    doors: DoorParams = DoorParams()
    evidence: EvidenceParams = EvidenceParams()
    passages: PassageParams = PassageParams()
    runner: RunnerParams = RunnerParams()

    # ------------------------------------------------------------------ derived values
    @property
    def forward_cells(self) -> float:
        """One forward step in cells (``env.forward_m`` / ``CELL_M``)."""
        return self.env.forward_m / CELL_M

    @property
    def sensor_range_cells(self) -> float:
        """The depth sensor's range in cells (``env.sensor_range_m`` / ``CELL_M``)."""
        return self.env.sensor_range_m / CELL_M

    @property
    def scan_views(self) -> int:
        """Turns (and views) of a 360-degree scan (``env.turn_deg``)."""
        return self.env.scan_views

    @property
    def needs_views(self) -> bool:
        """Whether the door source reads the camera frames (the environment must return them)."""
        return self.runner.door_source in ("detector", "rays")

    # ------------------------------------------------------------------ overrides
    def replace(self, overrides: Mapping[str, Any] | None = None, **kw) -> "Config":
        """A copy with ``overrides`` {dotted or bare key: value} (and keyword ones) applied; values
        are converted to the field's type. Raises :class:`ConfigError` naming the key."""
        tree = self.to_dict()
        for key, value in dict(overrides or {}, **kw).items():
            path = resolve_key(key)
            node = tree
            for part in path[:-1]:
                node = node[part]
            node[path[-1]] = value
        return Config.from_dict(tree)

    def to_dict(self) -> dict:
        """Nested plain dict (what ``config.json`` records)."""
        return _to_plain(dataclasses.asdict(self))

    @staticmethod
    def from_dict(tree: Mapping[str, Any]) -> "Config":
        """The tree from a nested dict (``to_dict``); missing keys keep their defaults, values are
        converted to the field's type and checked against the key's allowed values."""
        return _build(Config, tree, "")


def leaf_keys() -> list[str]:
    """Every dotted key of the tree, in field order."""
    return [".".join(p) for p, _ in _leaves(Config, ())]


def leaf_fields() -> list[tuple[str, type, dataclasses.Field]]:
    """(dotted key, field type, dataclass field) of every key, in field order (docs: ``table``)."""
    return [(".".join(p), _hints(owner)[p[-1]], next(f for f in dataclasses.fields(owner) if f.name == p[-1]))
            for p, owner in _leaves(Config, ())]


def sections() -> list[str]:
    """The dotted section paths ("env", "env.camera", "nav", ...)."""
    return sorted({".".join(k.split(".")[:i]) for k in leaf_keys() for i in range(1, k.count(".") + 1)})


def resolve_key(key: str) -> tuple[str, ...]:
    """The path of ``key`` (dotted, or a bare leaf name held by exactly one section); an unknown,
    ambiguous, renamed or removed key is a :class:`ConfigError` saying which key to use."""
    keys = leaf_keys()
    if key in keys:
        return tuple(key.split("."))
    owners = [k for k in keys if k.rsplit(".", 1)[-1] == key]
    if len(owners) == 1:
        return tuple(owners[0].split("."))
    if len(owners) > 1:
        raise ConfigError(f"ambiguous config key {key!r}: say which, one of {', '.join(owners)}")
    renamed = [new for old, new in RENAMED.items() if key in (old, old.rsplit(".", 1)[-1])]
    if renamed:
        raise ConfigError(f"config key {key!r} was renamed: use {' or '.join(renamed)}")
    gone = [(old, why) for old, why in REMOVED.items() if key in (old, old.rsplit(".", 1)[-1])]
    if gone:
        raise ConfigError(f"config key {gone[0][0]!r} was removed: {gone[0][1]}")
    close = difflib.get_close_matches(key, keys, n=3, cutoff=0.5) or difflib.get_close_matches(
        key, [k.rsplit(".", 1)[-1] for k in keys], n=3, cutoff=0.5)
    hint = f"; closest: {', '.join(close)}" if close else \
        f"; sections: {', '.join(f.name for f in dataclasses.fields(Config))}"
    raise ConfigError(f"unknown config key {key!r}{hint}")


# ---------------------------------------------------------------------------------------- internals
def _is_section(t) -> bool:
    return isinstance(t, type) and dataclasses.is_dataclass(t)


def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _leaves(cls, prefix: tuple) -> list[tuple[tuple, type]]:
    """(path, the section class that holds the leaf) of every key under ``cls``."""
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        t = hints[f.name]
        out += _leaves(t, prefix + (f.name,)) if _is_section(t) else [(prefix + (f.name,), cls)]
    return out


def _build(cls, tree: Mapping[str, Any], prefix: str):
    where = prefix.rstrip(".") or "root"
    if not isinstance(tree, Mapping):
        raise ConfigError(f"config section {where}: expected a mapping, got {tree!r}")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(tree) - names
    if unknown:
        resolve_key(f"{prefix}{sorted(unknown)[0]}")   # raises with the closest keys
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name in tree:
            t, key = hints[f.name], f"{prefix}{f.name}"
            kw[f.name] = _build(t, tree[f.name], key + ".") if _is_section(t) else convert(tree[f.name], t, key)
    try:
        made = cls(**kw)
        check(made)       # a section the kernels own (env.camera) cannot check itself
        return made
    except ConfigError:
        raise
    except (TypeError, ValueError) as e:
        raise ConfigError(f"config section {where}: {e}") from e


def _to_plain(x):
    if isinstance(x, dict):
        return {k: _to_plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_plain(v) for v in x]
    return x
