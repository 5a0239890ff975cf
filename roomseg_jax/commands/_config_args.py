"""The options every running command shares: ``--config FILE.yaml``, ``--set KEY=VALUE`` and
``--no-cache`` (read by ``cli.main``, which turns the compilation cache on before the command runs)."""

from __future__ import annotations


def add_config_arguments(p) -> None:
    p.add_argument("--config", metavar="FILE.yaml",
                   help="configuration keys (nested or dotted, e.g. frontier: {eps_cells: 5}); a run's "
                        "config.json works too")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="one configuration key, e.g. --set frontier.eps_cells=5 --set policy.max_escapes=3 "
                        "(repeatable; wins over --config and the shorthand options)")
    p.add_argument("--no-cache", action="store_true",
                   help="no persistent compilation cache (default: on, in $ROOMSEG_CACHE_DIR or "
                        "~/.cache/roomseg-jax/xla; ROOMSEG_NO_CACHE=1 turns it off too)")


def config_from_args(args, shorthand: dict):
    """(Config, explicit keys) from --config, then ``shorthand`` {dotted key: value} (options such
    as --door-source; None values are left out), then --set. Raises ``roomseg_jax.config.ConfigError``."""
    from roomseg_jax.config import Config, load_file, parse_assignment, resolve_key
    overrides = load_file(args.config) if getattr(args, "config", None) else {}
    overrides.update({k: v for k, v in shorthand.items() if v is not None})
    for text in getattr(args, "overrides", []) or []:
        key, value = parse_assignment(text)
        overrides[key] = value
    config = Config().replace(overrides)
    return config, {".".join(resolve_key(k)) for k in overrides}
