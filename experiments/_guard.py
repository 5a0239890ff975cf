"""Coverage guard of the experiment scripts: the episodes below a coverage threshold, with why they ended.

A table of means hides an episode that lost a quarter of the building. Table I and Table II print,
per map, every episode below ``THRESHOLD`` coverage with its termination and what it left
(``metrics.json``: ``rooms_left``, ``rooms_left_detail`` with each room's doors and the unobserved
area behind them, ``unobserved_m2_left``), and put the same lines in their markdown.
"""

from __future__ import annotations

THRESHOLD = 0.95


def describe(ep: dict) -> str:
    """One episode's line: coverage, steps, termination and the rooms it left (from its metrics.json)."""
    text = (f"episode {ep.get('episode', '?')}: coverage {100 * ep['coverage_ratio']:.1f} %, "
            f"{ep.get('steps', '?')} steps, termination \"{ep.get('termination', '?')}\"")
    left = ep.get("rooms_left_detail")
    if left is None:   # a frontier baseline, or an episode written before the stop check
        return text
    if not left:
        return text + ", no room left in its topology (the space missed lies behind no door it kept)"
    rooms = "; ".join(f"room {r['node']} ({r['reason']}, doors {[d['door'] for d in r['doors']]}, "
                      f"{r['unobserved_m2']:.1f} m2 unobserved)" for r in left)
    return text + f", {len(left)} rooms left, {ep.get('unobserved_m2_left', 0.0):.1f} m2 unobserved: {rooms}"


def low_coverage(episodes: list[dict], threshold: float = THRESHOLD) -> list[dict]:
    """The episodes (metrics dicts) whose coverage ratio is below ``threshold``, by episode id."""
    return sorted((e for e in episodes if e.get("coverage_ratio", 1.0) < threshold),
                  key=lambda e: e.get("episode", 0))


def guard_lines(label: str, episodes: list[dict], threshold: float = THRESHOLD) -> list[str]:
    """``label: ...`` lines, one per episode below ``threshold`` (none when every episode reaches it)."""
    return [f"{label}: {describe(e)}" for e in low_coverage(episodes, threshold)]


def report(lines: list[str], n_runs: int, threshold: float = THRESHOLD) -> str:
    """The guard's block for stdout and the markdown (``n_runs``: map x method runs checked)."""
    head = (f"Coverage guard: episodes below {100 * threshold:.0f} % coverage ({n_runs} "
            f"run{'' if n_runs == 1 else 's'} checked)")
    if not lines:
        return head + ": none."
    return "\n".join([head + ":", ""] + [f"- {line}" for line in lines])
