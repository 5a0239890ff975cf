"""The configuration of a run, written once: each section's dataclass field is a key's only
definition (type, default, allowed values, doc; :func:`key.key`). The flat key list, the command
line's checks before jax loads (this package imports no jax), the docs' key table and the rename
errors all derive from the fields.

Sections: ``env`` (with ``env.camera``, the kernels' ``CameraIntrinsics``), ``nav``, ``frontier``,
``policy``, ``doors``, ``evidence``, ``passages``, ``runner``; the tree is :class:`Config`.
The learned baseline's training and model configs (``learned/``) are the training script's own,
not keys of a run (docs/DECISIONS.md 11.3).
"""

from roomseg_jax.config.doors import DoorParams
from roomseg_jax.config.env import EnvParams
from roomseg_jax.config.evidence import EvidenceParams
from roomseg_jax.config.frontier import FrontierParams
from roomseg_jax.config.key import ConfigError
from roomseg_jax.config.nav import NavParams
from roomseg_jax.config.passages import PassageParams
from roomseg_jax.config.policy import NEXT_ROOM_ORDERS, PolicyParams
from roomseg_jax.config.runner import DOOR_SOURCES, RunnerParams
from roomseg_jax.config.text import load_file, parse_assignment, parse_value
from roomseg_jax.config.tree import REMOVED, RENAMED, Config, leaf_keys, resolve_key

__all__ = ["Config", "ConfigError", "EnvParams", "NavParams", "FrontierParams", "PolicyParams", "DoorParams",
           "EvidenceParams", "PassageParams", "RunnerParams", "DOOR_SOURCES", "NEXT_ROOM_ORDERS", "RENAMED",
           "REMOVED", "leaf_keys", "resolve_key", "parse_assignment", "parse_value", "load_file"]
