"""The configuration tree's dotted keys and value types without importing it: a bad ``--set`` key
or value is refused in a fraction of a second, before jax loads (``explore.config`` imports every
section's module).

``KEYS`` is the list ``explore.config.leaf_keys()`` gives, ``TYPES`` each key's type ("int",
"float", "bool", "str", "tuple", with "|None" where None is allowed) and ``DEFAULTS`` its default;
``tests/test_config.py`` checks that they agree with the tree, and
``python -m roomseg_jax.explore.config --write-keys`` writes them again. :func:`resolved_values`
gives the flat tree a set of overrides makes (what ``config_rules.check_values`` checks) and
:func:`load_file` reads a ``--config`` file, both without the tree. :func:`parse_value` is the one
reading of a value given as text and :func:`convert` the one value conversion (``explore.config``
and the CLI's input checks use both).
"""

from __future__ import annotations

import difflib
from typing import Any, Sequence

SECTIONS = ('env', 'nav', 'frontier', 'policy', 'doors', 'evidence', 'passages', 'runner')

# every dotted key of explore.config.Config, in field order
KEYS: tuple[str, ...] = (
    'env.camera.width',
    'env.camera.height',
    'env.camera.hfov_deg',
    'env.camera.height_m',
    'env.camera.max_depth_m',
    'env.forward_m',
    'env.turn_deg',
    'env.robot_radius_m',
    'env.sensor_range_m',
    'env.stride',
    'env.motion_noise_m',
    'env.turn_noise_deg',
    'env.depth_noise',
    'env.wall_fraction',
    'env.tall_band_m',
    'env.slide',
    'nav.success_radius_cells',
    'nav.waypoint_radius_cells',
    'nav.stg_radius_cells',
    'nav.turn_threshold_rad',
    'nav.inflate_cells',
    'nav.tight_inflate_cells',
    'nav.replan_every',
    'nav.stuck_frac',
    'nav.source_radius_cells',
    'nav.window_cells',
    'nav.window_margin_cells',
    'nav.window_levels',
    'frontier.eps_cells',
    'frontier.min_samples',
    'frontier.w_dist',
    'frontier.w_size',
    'frontier.door_thickness',
    'frontier.inflate_cells',
    'frontier.blacklist_radius',
    'frontier.min_group_cells',
    'frontier.rim_min_unseen_cells',
    'policy.max_escapes',
    'policy.min_progress_cells',
    'policy.min_room_cells',
    'policy.next_room_order',
    'policy.skip_seen_rooms',
    'policy.seen_from_anchors',
    'policy.stop_check',
    'policy.max_reopen',
    'policy.approach_unreachable',
    'policy.view_goals',
    'policy.view_min_cells',
    'policy.view_max_per_room',
    'policy.view_max_pocket_cells',
    'policy.view_rays',
    'policy.view_spacing_cells',
    'policy.view_near_share',
    'policy.view_radius_cells',
    'policy.stop_map_check',
    'policy.mouth_goals',
    'policy.stop_min_cells',
    'policy.stop_sight_cells',
    'doors.min_width_m',
    'doors.max_width_m',
    'doors.snap_radius',
    'doors.jamb_run_cells',
    'doors.match_radius_cells',
    'doors.behind_fraction',
    'doors.corner_jambs',
    'doors.crossing_reach',
    'doors.dedup_cells',
    'doors.parallel_dedup_cells',
    'doors.waypoint_factor',
    'doors.waypoint_shrink',
    'doors.waypoint_tries',
    'doors.vision_min_points',
    'evidence.strip_frac',
    'evidence.rows',
    'evidence.jamb_depth_tol_m',
    'evidence.box_bucket',
    'evidence.n_rays',
    'evidence.max_range',
    'evidence.gap',
    'evidence.free_radius',
    'passages.enabled',
    'passages.online',
    'passages.online_every_cells',
    'passages.online_growth',
    'passages.min_width_m',
    'passages.max_width_m',
    'passages.window_cells',
    'passages.max_ratio',
    'passages.min_side_ratio',
    'passages.min_area_m2',
    'passages.reach_m',
    'passages.reach_factor',
    'passages.nms_factor',
    'passages.wall_gaps',
    'passages.stub_cells',
    'passages.stub_side_cells',
    'passages.wall_tips',
    'passages.gap_score',
    'passages.tall_ends',
    'passages.thickness',
    'runner.door_source',
    'runner.step_budget',
    'runner.steps_per_m2',
    'runner.min_budget',
    'runner.frontier_goal_steps',
    'runner.rollout_cap',
    'runner.wake_fraction',
    'runner.max_idle',
    'runner.max_unmoved',
    'runner.label_grow_cells',
    'runner.min_room_m2',
    'runner.video',
    'runner.gt_door_range_cells',
    'runner.compact',
    'runner.compact_min',
    'runner.size_buckets',
    'runner.devices',
)   # written by explore.config.write_key_list


# each key's type, in KEYS order
TYPES: tuple[str, ...] = (
    'int',
    'int',
    'float',
    'float',
    'float',
    'float',
    'float',
    'float',
    'float',
    'int',
    'float',
    'float',
    'float',
    'float',
    'tuple',
    'bool',
    'float',
    'float',
    'float',
    'float',
    'int',
    'int',
    'int',
    'float',
    'int',
    'int',
    'int',
    'int',
    'float',
    'int',
    'float',
    'float',
    'int',
    'int',
    'int',
    'int',
    'int',
    'int',
    'float',
    'int',
    'str',
    'bool',
    'bool',
    'bool',
    'int',
    'bool',
    'bool',
    'int',
    'int',
    'int',
    'int',
    'int',
    'float',
    'float',
    'bool',
    'bool',
    'int',
    'int',
    'float',
    'float',
    'int',
    'int',
    'int',
    'float',
    'bool',
    'float',
    'float',
    'float',
    'float',
    'float',
    'int',
    'float',
    'float',
    'tuple',
    'float',
    'int',
    'int',
    'float',
    'float',
    'float',
    'bool',
    'bool',
    'int',
    'float',
    'float',
    'float',
    'int',
    'float',
    'float',
    'float',
    'float',
    'float',
    'float',
    'bool',
    'int',
    'int',
    'bool',
    'float',
    'bool',
    'int',
    'str',
    'int|None',
    'float',
    'int',
    'int',
    'int',
    'float',
    'int',
    'int',
    'int',
    'float',
    'bool',
    'float',
    'bool',
    'int',
    'int',
    'int',
)   # written by explore.config.write_key_list


# each key's default, in KEYS order
DEFAULTS: tuple[Any, ...] = (
    128,
    128,
    90.0,
    1.25,
    10.0,
    0.25,
    30.0,
    0.18,
    3.0,
    2,
    0.0,
    0.0,
    0.0,
    0.6,
    (2.35, 2.45),
    True,
    10.0,
    3.0,
    5.0,
    0.2617993877991494,
    3,
    2,
    5,
    0.8,
    2,
    320,
    40,
    3,
    10.0,
    15,
    1.0,
    2.0,
    3,
    1,
    10,
    10,
    50,
    3,
    5.0,
    400,
    'tour',
    True,
    True,
    True,
    1,
    True,
    True,
    200,
    2,
    2000,
    180,
    3,
    0.8,
    3.0,
    True,
    True,
    200,
    20,
    0.6,
    1.3,
    3,
    4,
    2,
    0.7,
    True,
    1.0,
    8.0,
    25.0,
    0.85,
    0.9,
    12,
    1.0,
    0.15,
    (0.3, 0.7),
    0.3,
    16,
    360,
    120.0,
    15.0,
    30.0,
    True,
    True,
    200,
    0.1,
    0.5,
    3.5,
    12,
    0.7,
    0.6,
    2.0,
    3.0,
    1.5,
    0.0,
    True,
    3,
    6,
    True,
    1.0,
    True,
    3,
    'detector',
    None,
    20.0,
    300,
    20,
    40,
    0.25,
    8,
    32,
    1,
    1.0,
    False,
    70.0,
    True,
    8,
    8,
    0,
)   # written by explore.config.write_key_list


class ConfigError(ValueError):
    """A configuration key or value that does not fit the tree (raised before any work starts)."""


def resolve(key: str, keys: Sequence[str] = KEYS) -> tuple[str, ...]:
    """The path of ``key`` (dotted, or a bare leaf name held by exactly one section); an unknown or
    ambiguous key is a :class:`ConfigError` naming the closest valid keys."""
    keys = list(keys)
    if key in keys:
        return tuple(key.split("."))
    owners = [k for k in keys if k.rsplit(".", 1)[-1] == key]
    if len(owners) == 1:
        return tuple(owners[0].split("."))
    if len(owners) > 1:
        raise ConfigError(f"ambiguous config key {key!r}: say which, one of {', '.join(owners)}")
    close = difflib.get_close_matches(key, keys, n=3, cutoff=0.5) or difflib.get_close_matches(
        key, [k.rsplit(".", 1)[-1] for k in keys], n=3, cutoff=0.5)
    hint = f"; closest: {', '.join(close)}" if close else f"; sections: {', '.join(SECTIONS)}"
    raise ConfigError(f"unknown config key {key!r}{hint}")


_WANT = {"bool": "true or false", "int": "an integer", "float": "a number", "str": "a string", "tuple": "a list"}


def convert(value: Any, kind: str, key: str) -> Any:
    """``value`` (from YAML or JSON) as type ``kind`` ("int", "float", "bool", "str", "tuple", with
    "|None" for an optional field; any other kind passes through); a :class:`ConfigError` otherwise."""
    base, _, none = kind.partition("|")
    if none and (value is None or (isinstance(value, str) and value.lower() in ("none", "null", ""))):
        return None
    if base == "bool":
        if isinstance(value, bool):
            return value
    elif base == "int":
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
    elif base == "float":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif base == "str":
        if isinstance(value, str):
            return value
    elif base == "tuple":
        if isinstance(value, (list, tuple)):
            return tuple(float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value)
    else:
        return value
    raise ConfigError(f"config key {key}: expected {_WANT.get(base, base)}, got {value!r}")


def check(key: str, value: Any) -> Any:
    """``value`` converted for ``key`` (dotted or bare), as the tree would take it."""
    path = ".".join(resolve(key))
    kinds = dict(zip(KEYS, TYPES))
    return convert(value, kinds.get(path, "any"), path)


def parse_value(raw: str) -> Any:
    """A value given as text (the VALUE of ``--set KEY=VALUE``) read as a YAML scalar
    (``5`` -> 5, ``true`` -> True, ``[1, 2]`` -> [1, 2]); blank text, or text that is not YAML, stays
    the string. The key's type is checked afterwards (:func:`check`, :func:`convert`)."""
    import yaml
    try:
        return yaml.safe_load(raw) if raw.strip() else raw
    except yaml.YAMLError:
        return raw


def section_keys(keys: Sequence[str] = KEYS) -> set[str]:
    """The dotted section paths of ``keys`` ("env", "env.camera", ...)."""
    return {".".join(k.split(".")[:i]) for k in keys for i in range(1, k.count(".") + 1)}


def resolved_values(overrides: dict[str, Any]) -> dict[str, Any]:
    """{dotted key: value} of the whole tree: ``DEFAULTS`` with ``overrides`` {dotted or bare key:
    value} converted to each key's type. Raises :class:`ConfigError` naming the key."""
    values = dict(zip(KEYS, DEFAULTS))
    kinds = dict(zip(KEYS, TYPES))
    for key, value in overrides.items():
        path = ".".join(resolve(key))
        values[path] = convert(value, kinds[path], path)
    return values


def load_file(path, keys: Sequence[str] = KEYS) -> dict[str, Any]:
    """{dotted key: value} of a YAML (or JSON) configuration file, nested or dotted, or a run's
    ``config.json`` (its ``config`` entry); each key is checked against ``keys``."""
    from pathlib import Path

    import yaml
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
    sections = section_keys(keys)
    flat: dict[str, Any] = {}

    def walk(d, prefix):
        for k, v in d.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict) and key in sections:
                walk(v, key + ".")
            else:
                flat[key] = v
    walk(data, "")
    for key in flat:
        resolve(key, keys)
    return flat
