"""The coverage guard of the Table I / Table II scripts (issue 19): episodes below 95 % coverage are
listed per map with their termination and the rooms they left."""

from experiments import _guard
from experiments.table2_exploration import markdown, summarise

LOW = dict(episode=3, coverage_ratio=0.62, coverage_m2=100.0, wall_s=1.0, steps=1300, termination="rooms left", rooms_left=1,
           unobserved_m2_left=11.0, rooms_left_detail=[dict(node=4, reason="unreachable", unobserved_m2=11.0,
                                                             doors=[dict(door=2, ends=[], waypoint=None, width_m=0.9)])])
FINE = dict(episode=0, coverage_ratio=0.99, coverage_m2=160.0, wall_s=1.0, steps=800, termination="all rooms explored", rooms_left=0,
            unobserved_m2_left=0.0, rooms_left_detail=[])


def test_only_episodes_below_the_threshold_are_listed_with_what_they_left():
    lines = _guard.guard_lines("office_700 ours", [FINE, LOW])
    assert len(lines) == 1
    assert lines[0].startswith("office_700 ours: episode 3: coverage 62.0 %, 1300 steps, termination \"rooms left\"")
    assert "room 4 (unreachable, doors [2], 11.0 m2 unobserved)" in lines[0]
    assert "no room left in its topology" in _guard.describe(dict(FINE, coverage_ratio=0.8))
    wfd = dict(episode=1, coverage_ratio=0.5, steps=25, termination="step budget")   # no rooms at all
    assert _guard.describe(wfd) == 'episode 1: coverage 50.0 %, 25 steps, termination "step budget"'
    assert _guard.report([], 4).endswith("(4 runs checked): none.")


def test_table2_markdown_carries_the_guard():
    rows = [summarise("office_700", "ours", [FINE, LOW])]
    guard = _guard.report(_guard.guard_lines("office_700 ours", [FINE, LOW]), 1)
    md = markdown(rows, ["ours"], "python -m experiments.table2_exploration", 0, 2, guard)
    assert "Coverage guard: episodes below 95 % coverage (1 run checked):" in md
    assert "- office_700 ours: episode 3" in md
