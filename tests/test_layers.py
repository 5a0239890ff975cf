"""The layers import one way (issue 38; docs/ARCHITECTURE.md, "Layers"), read from the imports (ast)
of every module, function-level imports included: kernels import only kernels/, jax and numpy;
nothing imports the command line but the command line; the controller (explore/) never imports
commands, experiments or benchmarks, and inside it no wing imports a wing above it (run > policy >
rooms, doors); the detector never imports the controller or the benchmarks; the configuration
imports no jax; ``CELL_M`` is defined once."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("roomseg_jax", "detector")
# (importing file, imported module) still waiting for another change; each must still be needed
# the demo suite moved into commands/demo.py (38-wings), which two benchmarks import from there (up):
# it belongs below the command line (a follow-up of issue 38)
PENDING: set = set()   # (file, import) edges allowed for now; none


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; ``from a import b`` gives ``a`` and ``a.b``)."""
    here = _module(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else [])) \
                if node.level else node.module
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def _edges() -> list[tuple[str, str]]:
    """(file relative to the repository, imported module) of every module of the packages."""
    return [(path.relative_to(ROOT).as_posix(), name)
            for pkg in PACKAGES for path in sorted((ROOT / pkg).rglob("*.py")) for name in _imports(path)]


def _under(name: str, *prefixes: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _broken(rule) -> list[tuple[str, str]]:
    return sorted(e for e in _edges() if rule(*e) and e not in PENDING)


def test_kernels_import_only_kernels_jax_and_numpy():
    def bad(file, name):
        return file.startswith("roomseg_jax/kernels/") and not (
            _under(name, "roomseg_jax.kernels", "jax", "jaxlib", "numpy", "chex")
            or name.split(".")[0] in sys.stdlib_module_names)
    assert _broken(bad) == []


def test_only_the_command_line_imports_the_command_line():
    def bad(file, name):
        return _under(name, "roomseg_jax.commands", "roomseg_jax.cli") and not (
            file == "roomseg_jax/cli.py" or file.startswith("roomseg_jax/commands/"))
    assert _broken(bad) == []


def test_the_controller_never_imports_commands_experiments_or_benchmarks():
    def bad(file, name):
        return file.startswith("roomseg_jax/explore/") and _under(
            name, "roomseg_jax.commands", "roomseg_jax.cli", "experiments", "roomseg_jax.benchmarks")
    assert _broken(bad) == []


def test_the_detector_never_imports_the_controller_or_the_benchmarks():
    def bad(file, name):
        return file.startswith("detector/") and _under(name, "roomseg_jax.explore", "roomseg_jax.benchmarks")
    assert _broken(bad) == []


@pytest.mark.parametrize("wing, above", [("doors", ("rooms", "policy", "run")), ("rooms", ("doors", "policy", "run")),
                                         ("policy", ("run",))])
def test_the_wings_import_only_downward(wing, above):
    def bad(file, name):
        return file.startswith(f"roomseg_jax/explore/{wing}/") and _under(
            name, *(f"roomseg_jax.explore.{w}" for w in above))
    assert _broken(bad) == []


def test_the_configuration_imports_no_jax_and_nothing_above_it():
    allowed = ("roomseg_jax.config", "roomseg_jax.kernels.camera", "roomseg_jax.sim.grid", "yaml")

    def bad(file, name):
        return file.startswith("roomseg_jax/config/") and not (
            _under(name, *allowed) or name.split(".")[0] in sys.stdlib_module_names)
    assert _broken(bad) == []


def test_pending_exceptions_are_still_needed():
    """An exception left after its fix lands would hide a new import of the same kind: remove it."""
    edges = set(_edges())
    assert {e for e in PENDING if e not in edges} == set()


@pytest.mark.parametrize("name", ["CELL_M"])
def test_a_constant_is_defined_once(name):
    where = []
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                targets = node.targets if isinstance(node, ast.Assign) else \
                    [node.target] if isinstance(node, ast.AnnAssign) else []
                if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                    where.append(path.relative_to(ROOT).as_posix())
    assert where == ["roomseg_jax/sim/grid.py"]
