"""The scene specs' parsers: ``procedural:KIND[:seed=N][:clutter=X]`` and a map file's modifiers
``PATH[:robot=L][:seed=N][:frames=gt|geometry]`` (issue 41).

Used by the input checks (``commands._validate``, before jax is imported) and by the loader
(``sim.maps_io.scene_from_spec``), so a spec the checks accept is the scene the loader builds. The
standard library only: importing this module imports neither numpy nor jax.
"""

from __future__ import annotations

import math
import re

PROCEDURAL_KINDS = ("apartment", "office")   # sim.generator.KINDS (checked by tests/test_cli.py)
# every seed a command takes (--seed, seed=N): a non-negative int32, so jax.random.PRNGKey (and the
# fold_in of the episode ids) keeps it whole; without x64 it keeps the low 32 bits only (2 ** 32 gives
# seed 0's key). numpy's default_rng takes any non-negative integer.
MAX_SEED = 2 ** 31 - 1
DEFAULT_CLUTTER = 0.3   # share of furniture, in [0, 1] (sim.generator.generate)

FRAME_SOURCES = ("gt", "geometry")   # where a real map's door frames come from (sim.maps_io.extrude)
MAX_ROBOT_LEVEL = 3                 # sim.robot_map.MAX_LEVEL (checked by tests/test_robot_map.py)

__all__ = ["PROCEDURAL_KINDS", "MAX_SEED", "DEFAULT_CLUTTER", "FRAME_SOURCES", "MAX_ROBOT_LEVEL",
           "parse_procedural", "parse_map_modifiers"]


def parse_procedural(spec: str, default_seed: int = 0) -> dict:
    """``procedural:KIND[:seed=N][:clutter=X]`` -> {"kind": str, "seed": int, "clutter": float}
    (``default_seed`` and :data:`DEFAULT_CLUTTER` where a field is not given).

    Raises ValueError for a kind not in :data:`PROCEDURAL_KINDS`, an unknown field, a field given
    twice, a seed outside 0..:data:`MAX_SEED` or a clutter outside [0, 1]; the message says what was
    expected, and the caller names the spec."""
    kind, *opts = spec.split(":")[1:] or [""]
    if kind not in PROCEDURAL_KINDS:
        raise ValueError(f"kind must be one of {', '.join(PROCEDURAL_KINDS)}, got {kind!r} "
                         "(procedural:KIND[:seed=N][:clutter=X])")
    out = {"kind": kind, "seed": int(default_seed), "clutter": DEFAULT_CLUTTER}
    seen = set()
    for opt in opts:
        key, sep, value = opt.partition("=")
        if key not in ("seed", "clutter") or not sep:
            raise ValueError(f"unknown field {opt!r}; expected seed=N or clutter=X")
        if key in seen:
            raise ValueError(f"field {key} given twice")
        seen.add(key)
        if key == "seed":
            if not re.fullmatch(r"[0-9]+", value) or int(value) > MAX_SEED:
                raise ValueError(f"field seed={value!r}: expected an integer in 0..{MAX_SEED}")
            out["seed"] = int(value)
        else:
            try:
                x = float(value)
            except ValueError:
                x = float("nan")
            if not (math.isfinite(x) and 0.0 <= x <= 1.0):
                raise ValueError(f"field clutter={value!r}: expected a number in [0, 1]")
            out["clutter"] = x
    return out


def parse_map_modifiers(spec: str) -> dict:
    """``PATH[:robot=L][:seed=N][:frames=gt|geometry]`` -> {"path": str, "robot": int, "seed": int,
    "frames": str}: ``robot`` the robot-map level 0..:data:`MAX_ROBOT_LEVEL` (``sim.robot_map``; 0, the
    default, is the clean map), ``seed`` that model's seed (default 0), ``frames`` where the world's
    door frames come from (``gt``, the default: the ground truth's narrow cuts; ``geometry``: gaps
    found from the map alone, ``sim.openings``). A spec without modifiers is returned as its path.

    Raises ValueError for an unknown field, a field given twice or a value out of range; the
    message says what was expected, and the caller names the spec."""
    path, *opts = spec.split(":")
    out = {"path": path, "robot": 0, "seed": 0, "frames": "gt"}
    seen = set()
    for opt in opts:
        key, sep, value = opt.partition("=")
        if key not in ("robot", "seed", "frames") or not sep:
            raise ValueError(f"unknown field {opt!r}; expected robot=L, seed=N or frames=gt|geometry")
        if key in seen:
            raise ValueError(f"field {key} given twice")
        seen.add(key)
        if key == "frames":
            if value not in FRAME_SOURCES:
                raise ValueError(f"field frames={value!r}: expected one of {', '.join(FRAME_SOURCES)}")
            out["frames"] = value
            continue
        top = MAX_ROBOT_LEVEL if key == "robot" else MAX_SEED
        if not re.fullmatch(r"[0-9]+", value) or int(value) > top:
            raise ValueError(f"field {key}={value!r}: expected an integer in 0..{top}")
        out[key] = int(value)
    return out
