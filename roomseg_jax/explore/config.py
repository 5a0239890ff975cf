"""One configuration tree for an exploration run: every tunable of the method, one default per fact.

``Config(env, nav, frontier, policy, doors, evidence, passages, runner)``; each section is the frozen
parameter class of the module that uses it (``sim.env.EnvParams``, ``navigate.NavParams``,
``frontiers.FrontierParams``, ``policy.PolicyParams``, ``doors.DoorParams``,
``door_evidence.EvidenceParams``, ``passages.PassageParams``, :class:`RunnerParams`). Values that follow from others are computed
from the one place they are set: the forward step in cells (``env.forward_m``), the scan length
(``env.turn_deg``), the door evidence's range (``env.sensor_range_m``), the cell size
(``sim.scene.CELL_M``).

Dotted keys address the leaves (``frontier.eps_cells``, ``env.camera.width``); a bare leaf name is
accepted where exactly one section has it (``eps_cells``), and an unknown or ambiguous key is a
:class:`ConfigError` naming the closest valid keys. Values given as text (``--set KEY=VALUE``,
``--grid KEY=V1,V2``) are read as YAML scalars and converted to the field's type; a
``--config FILE.yaml`` holds the same keys, nested or dotted. ``config.json`` of a run records
``Config.to_dict()``, which ``Config.from_dict`` reads back.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any, Mapping

from roomseg_jax import config_rules
from roomseg_jax import config_keys
from roomseg_jax.config_keys import ConfigError  # one class, shared with the jax-free key check
from roomseg_jax.config_keys import parse_value  # the one reading of text values (experiments import it from here)
from roomseg_jax.explore.doors.evidence import EvidenceParams
from roomseg_jax.explore.doors.extraction import DoorParams
from roomseg_jax.explore.policy.frontiers import FrontierParams
from roomseg_jax.explore.navigate import NavParams
from roomseg_jax.explore.rooms.passages import PassageParams
from roomseg_jax.explore.policy.room_policy import PolicyParams
from roomseg_jax.sim.env import EnvParams
from roomseg_jax.sim.scene import CELL_M


@dataclasses.dataclass(frozen=True)
class RunnerParams:
    """The batch runner's bookkeeping: door source, step budgets, rollout cadence, batch compaction."""

    door_source: str = "detector"      # "detector" (the paper) | "rays" | "gt" (oracle, for tests) | "none"
    step_budget: int | None = None     # steps per episode; None: steps_per_m2 x the free area
    steps_per_m2: float = 20.0         # 1000 steps for a ~50 m2 home
    min_budget: int = 300
    frontier_goal_steps: int = 20      # steps per frontier goal (the authors' 20)
    rollout_cap: int = 40              # steps one rollout may run before the host looks again
    wake_fraction: float = 0.25        # a rollout ends once this share of the live agents waits for the host
    max_idle: int = 8                  # goals in a row without a move -> "stuck"
    max_unmoved: int = 32              # goals in a row without a move, reached ones too -> "stuck" (a policy cycling in place)
    label_grow_cells: int = 1          # final labels take this ring of obstacle cells (depth points spill ~1 cell)
    min_room_m2: float = 1.0           # final label regions under this area (m2) merge into a neighbour (0: keep all)
    video: bool = False                # write episode_<k>/replay.mp4: map, pose, doors, rooms per scan (explore/run/replay.py)
    gt_door_range_cells: float = 70.0  # gt doors: seen once their middle is explored and this near
    compact: bool = True               # shrink the device batch as its episodes end (same results, less waste)
    compact_min: int = 8               # never below this many slots: each new batch size compiles the rollout once
    size_buckets: int = 8              # grids padded to a size ladder of this many steps per doubling (0: off), so maps of many sizes share compiled programs; outputs identical
    devices: int = 0                   # local JAX devices the batch is sharded over (0: all, at most one per episode; 1: no sharding; explore/run/sharding.py); outputs identical

    def __post_init__(self):
        config_rules.check("runner", self)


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
    def door_source(self) -> str:
        return self.runner.door_source

    @property
    def needs_views(self) -> bool:
        """Whether the door source reads the camera frames (the environment must return them)."""
        return self.runner.door_source in ("detector", "rays")

    # ------------------------------------------------------------------ overrides
    def replace(self, overrides: Mapping[str, Any] | None = None, **kw) -> "Config":
        """A copy with ``overrides`` {dotted or bare key: value} (and keyword ones) applied; values
        are converted to the field's type. Raises :class:`ConfigError` naming the key."""
        items = dict(overrides or {}, **kw)
        tree = self.to_dict()
        for key, value in items.items():
            path = resolve_key(key)
            node = tree
            for part in path[:-1]:
                node = node[part]
            node[path[-1]] = _convert(value, _field_type(path), ".".join(path))
        try:
            return Config.from_dict(tree)
        except (TypeError, ValueError) as e:
            if isinstance(e, ConfigError):
                raise
            raise ConfigError(f"{', '.join(items)}: {e}") from e

    def to_dict(self) -> dict:
        """Nested plain dict (what ``config.json`` records)."""
        return _to_plain(dataclasses.asdict(self))

    @staticmethod
    def from_dict(tree: Mapping[str, Any]) -> "Config":
        """The tree from a nested dict (``to_dict``); missing keys keep their defaults."""
        return _build(Config, tree, "")


def leaf_keys() -> list[str]:
    """Every dotted key of the tree, in field order."""
    return [".".join(p) for p in _leaf_paths(Config, ())]


def resolve_key(key: str) -> tuple[str, ...]:
    """The path of ``key`` (dotted, or a bare leaf name held by exactly one section)."""
    return config_keys.resolve(key, leaf_keys())


def write_key_list(path: str | Path | None = None) -> Path:
    """Writes ``leaf_keys()``, their types and defaults into ``roomseg_jax/config_keys.py`` (``KEYS``,
    ``TYPES``, ``DEFAULTS``)."""
    import re
    path = Path(path or Path(config_keys.__file__))
    text = path.read_text()
    keys = leaf_keys()
    types = [_kind(_field_type(tuple(k.split(".")))) for k in keys]
    flat = _flat(Config().to_dict())
    defaults = [tuple(v) if isinstance(v, list) else v for v in (flat[k] for k in keys)]
    for name, kind, items in (("KEYS", "str", keys), ("TYPES", "str", types), ("DEFAULTS", "Any", defaults)):
        line = f"{name}: tuple[{kind}, ...] = (" + "".join(f"\n    {v!r}," for v in items) + "\n)   #"
        text = re.sub(name + r": tuple\[\w+, \.\.\.\] = \((?:.|\n)*?\n\)   #", lambda m: line, text, count=1)
    path.write_text(text)
    return path


def parse_assignment(text: str) -> tuple[str, Any]:
    """'KEY=VALUE' -> (key, value read as a YAML scalar); the key is checked against the tree."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"expected KEY=VALUE (e.g. frontier.eps_cells=5), got {text!r}")
    resolve_key(key)
    return key, parse_value(raw)


def load_file(path: str | Path) -> dict[str, Any]:
    """{dotted key: value} of a YAML (or JSON) configuration file, nested or dotted, or a run's
    ``config.json`` (its ``config`` entry); ``config_keys.load_file`` against the tree's keys."""
    return config_keys.load_file(path, leaf_keys())


# ---------------------------------------------------------------------------------------- internals
def _is_dataclass_type(t) -> bool:
    return isinstance(t, type) and dataclasses.is_dataclass(t)


def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _leaf_paths(cls, prefix: tuple) -> list[tuple]:
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        t = hints[f.name]
        if _is_dataclass_type(t):
            out += _leaf_paths(t, prefix + (f.name,))
        else:
            out.append(prefix + (f.name,))
    return out


def _field_type(path: tuple) -> Any:
    cls = Config
    for part in path[:-1]:
        cls = _hints(cls)[part]
    return _hints(cls)[path[-1]]


def _kind(t: Any) -> str:
    """The ``config_keys`` type name of a field type (int, float, bool, str, tuple, ``X | None``)."""
    args = typing.get_args(t)
    optional = bool(args) and type(None) in args
    if optional:
        t = next(a for a in args if a is not type(None))
    origin = typing.get_origin(t) or t
    name = {bool: "bool", int: "int", float: "float", str: "str", tuple: "tuple"}.get(origin, "any")
    return name + ("|None" if optional else "")


def _convert(value: Any, t: Any, key: str) -> Any:
    """``value`` as type ``t`` (int, float, bool, str, tuple, or ``X | None``; ``config_keys.convert``)."""
    return config_keys.convert(value, _kind(t), key)


def _build(cls, tree: Mapping[str, Any], prefix: str):
    if not isinstance(tree, Mapping):
        raise ConfigError(f"config section {prefix.rstrip('.') or 'root'}: expected a mapping, got {tree!r}")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(tree) - names
    if unknown:
        resolve_key(f"{prefix}{sorted(unknown)[0]}")   # raises with the closest keys
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name not in tree:
            continue
        t = hints[f.name]
        key = f"{prefix}{f.name}"
        kw[f.name] = (_build(t, tree[f.name], key + ".") if _is_dataclass_type(t)
                      else _convert(tree[f.name], t, key))
    try:
        return cls(**kw)
    except ValueError as e:
        raise ConfigError(f"config section {prefix.rstrip('.') or 'root'}: {e}") from e


def _flat(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{dotted key: value} of a nested dict."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _to_plain(x):
    if isinstance(x, dict):
        return {k: _to_plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_plain(v) for v in x]
    return x


if __name__ == "__main__":
    import sys
    if sys.argv[1:] == ["--write-keys"]:
        print(write_key_list())
    else:
        print("\n".join(leaf_keys()))
