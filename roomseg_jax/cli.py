"""The ``roomseg`` command line: one sub-command per module in ``roomseg_jax.commands``.

Each command module defines ``add_arguments(parser)`` and ``main(args) -> int``.
Modules are imported only when their command runs, so ``roomseg --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# command name -> (module under roomseg_jax.commands, one-line help)
COMMANDS = {
    "demo": ("demo", "the main job on the embedded default: procedural cluttered apartments, several starts"),
    "run": ("run", "run K active-segmentation episodes on a map (ipa PNG, ROS YAML or procedural spec)"),
    "segment": ("segment", "offline segmentation of a complete map (morphological | distance | voronoi)"),
    "render": ("render", "draw one scan's RGB, depth and surface-id views and the top-down scene"),
    "bench": ("bench", "benchmark tables: project vs reference in the same run, with ratios"),
    "detector-eval": ("detector_eval", "door detector AP and door-extraction precision / recall"),
}


def _load(command: str):
    return importlib.import_module(f"roomseg_jax.commands.{COMMANDS[command][0]}")


def build_parser(selected: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="roomseg", description="Active room segmentation with a JAX batch engine.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (_, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == selected:  # only the command that runs imports its module
            _load(name).add_arguments(p)
    return parser


# the commands that compute get the persistent compilation cache (``roomseg_jax.compile_cache``); run
# and demo take --no-cache, every one of them honours ROOMSEG_NO_CACHE. bench measures compile time.
CACHED = ("demo", "run", "render", "detector-eval")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    selected = next((a for a in argv if a in COMMANDS), None)
    args = build_parser(selected).parse_args(argv)
    if args.command in CACHED:  # before the command's first compile
        from roomseg_jax import compile_cache
        compile_cache.meter()
        compile_cache.enable(off=getattr(args, "no_cache", False))
    return int(_load(args.command).main(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
