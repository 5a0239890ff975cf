"""Layers one way (docs/ARCHITECTURE.md, "Layers"): the detector imports nothing from the
controller, and inside explore/ no wing imports a wing above it (run > policy > rooms, doors)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth (lazy imports inside functions too)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return out


def _offenders(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    return sorted(f"{p.relative_to(ROOT)} imports {m}" for p in (ROOT / folder).rglob("*.py")
                  for m in _imports(p) if m.startswith(forbidden))


def test_the_detector_imports_nothing_from_the_controller():
    assert _offenders("detector", ("roomseg_jax.explore", "roomseg_jax.benchmarks")) == []


def test_the_wings_import_only_downward():
    explore = "roomseg_jax.explore."
    assert _offenders("roomseg_jax/explore/doors", tuple(explore + w for w in ("rooms", "policy", "run"))) == []
    assert _offenders("roomseg_jax/explore/rooms", tuple(explore + w for w in ("doors", "policy", "run"))) == []
    assert _offenders("roomseg_jax/explore/policy", (explore + "run",)) == []
