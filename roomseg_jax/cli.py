"""The ``roomseg`` command line: one sub-command per module in ``roomseg_jax.commands``.

Each command module defines ``add_arguments(parser)`` and ``main(args) -> int``, and may define
``validate(args)``: the checks that need neither jax nor torch. Modules are imported only when their
command runs, so ``roomseg --help`` stays fast, and ``validate`` runs before the compilation cache
(which imports jax) so that a bad input is refused in about a second.

What a user sees on failure (issue 18): a bad input is one line on stderr, ``roomseg <cmd>: error:
...``, exit code 2 (argument errors included); any other exception is one line saying an internal
error happened and where its traceback was written, exit code 1. No traceback reaches the terminal.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

# command name -> (module under roomseg_jax.commands, one-line help)
COMMANDS = {
    "demo": ("demo", "the main job on the embedded default: procedural cluttered apartments, several starts"),
    "run": ("run", "run K active-segmentation episodes on a map (ipa PNG, ROS YAML or procedural spec)"),
    "segment": ("segment", "offline segmentation of a complete map (morphological | distance | voronoi)"),
    "query": ("query", "the room at a map-frame point of a result, its neighbours and the doors between them"),
    "render": ("render", "draw one scan's RGB, depth and surface-id views and the top-down scene"),
    "bench": ("bench", "benchmark tables: project vs reference in the same run, with ratios"),
    "detector-eval": ("detector_eval", "door detector AP and door-extraction precision / recall"),
}


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (argparse prints the usage block first otherwise)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _load(command: str):
    return importlib.import_module(f"roomseg_jax.commands.{COMMANDS[command][0]}")


def build_parser(selected: str | None = None) -> argparse.ArgumentParser:
    parser = _Parser(prog="roomseg", description="Active room segmentation with a JAX batch engine.")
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
# ROOMSEG_TRACEBACK=1: an internal error raises as usual (for debugging) instead of the one-line report
TRACEBACK_ENV = "ROOMSEG_TRACEBACK"


def _log_path(command: str, args) -> Path:
    """Where an internal error's traceback goes: the command's output folder when it exists (run,
    segment, demo), else a new file in the temporary folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = getattr(args, "out", None) if command in ("run", "segment", "demo") else None
    if out is not None and Path(out).is_dir() and os.access(out, os.W_OK):
        return Path(out) / f"roomseg-{command}-error-{stamp}.log"
    fd, name = tempfile.mkstemp(prefix=f"roomseg-{command}-error-{stamp}-", suffix=".log")
    os.close(fd)
    return Path(name)


def _internal_error(command: str, args, argv: list[str]) -> int:
    text = f"roomseg {' '.join(argv)}\n\n{traceback.format_exc()}"
    exc = sys.exc_info()[1]
    what = f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:300]
    try:
        path = _log_path(command, args)
        path.write_text(text)
        where = f"the full log is in {path}"
    except OSError:
        where = "the log could not be written"
    print(f"roomseg {command}: internal error ({what}); {where}", file=sys.stderr)
    return 1


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    selected = next((a for a in argv if a in COMMANDS), None)
    args = build_parser(selected).parse_args(argv)
    from roomseg_jax.commands._validate import UsageError, report
    command = args.command
    try:
        from roomseg_jax import env_vars          # every variable the project reads, before any use
        env_vars.check(jax=command in CACHED or command == "bench")
        if command in CACHED or command == "bench":   # before jax starts (and --devices is checked)
            from roomseg_jax import host_devices
            host_devices.configure()                     # a CPU's batch over two host devices
        mod = _load(command)
        if hasattr(mod, "validate"):   # before anything imports jax or torch
            args._checked = mod.validate(args)
        if command in CACHED:          # before the command's first compile
            from roomseg_jax import compile_cache
            compile_cache.meter()
            compile_cache.enable(off=getattr(args, "no_cache", False))
        return int(mod.main(args) or 0)
    except UsageError as e:
        return report(command, e)
    except KeyboardInterrupt:
        print(f"roomseg {command}: interrupted (a run resumes where it stopped with the same arguments)",
              file=sys.stderr)
        return 130
    except Exception:  # noqa: BLE001 - the user sees one line; the traceback goes to the log
        if os.environ.get(TRACEBACK_ENV, "").strip() not in ("", "0"):
            raise
        return _internal_error(command, args, argv)


if __name__ == "__main__":
    sys.exit(main())
