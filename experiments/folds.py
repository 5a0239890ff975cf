"""The fixed split of the 13 real development maps (issue 41; docs/DECISIONS.md): every script that
names a set of real maps imports it from here.

Fold A (development): rules and constants are chosen on these maps (and on procedural and degraded
data). Fold B (figures only): reported once, after the choice, as the headline; never looked at while
choosing. The split was written before any tuning and does not change.
"""

from __future__ import annotations

FOLD_A = ("NLB", "lab_f_scan", "lab_ipa", "office_a", "office_b", "office_d", "office_i")
FOLD_B = ("lab_a_scan", "lab_b_scan", "lab_c_scan", "office_c", "office_f", "office_g")
ALL_MAPS = tuple(sorted(FOLD_A + FOLD_B))
FOLDS = {"A": FOLD_A, "B": FOLD_B}

__all__ = ["FOLD_A", "FOLD_B", "ALL_MAPS", "FOLDS", "fold_of", "maps_of"]


def fold_of(name: str) -> str:
    """"A" or "B" for a development map; ValueError naming the map otherwise."""
    for fold, maps in FOLDS.items():
        if name in maps:
            return fold
    raise ValueError(f"map {name!r} is in no fold; expected one of {', '.join(ALL_MAPS)}")


def maps_of(fold: str) -> tuple[str, ...]:
    """The maps of fold "A", "B" or "all"."""
    if fold == "all":
        return ALL_MAPS
    if fold not in FOLDS:
        raise ValueError(f"fold must be A, B or all, got {fold!r}")
    return FOLDS[fold]
