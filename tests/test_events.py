"""The episode event record and its log (``export.events``): lines in order, read back equal, bad input
named."""

from __future__ import annotations

import pytest

from roomseg_jax.export.events import KINDS, Event, EventLog, read_events


def test_round_trip(tmp_path):
    events = [Event("room_entered", 0, episode=3, room=1, xy=(1.25, -0.5)),
              Event("door_found", 12, episode=3, door=4, xy=(2.0, 1.0), detail={"width_m": 0.9, "kind": "door"}),
              Event("goal_chosen", 12, episode=3, room=1, reason="frontier"),
              Event("stop", 480, episode=3, reason="all rooms explored")]
    with EventLog(tmp_path / "ep" / "events.jsonl", mode="w") as log:
        for e in events:
            log.emit(e)
    assert read_events(tmp_path / "ep" / "events.jsonl") == events
    assert (tmp_path / "ep" / "events.jsonl").read_text().count("\n") == 4
    assert set(KINDS) >= {"room_entered", "room_closed", "door_found", "passage_cut", "goal_chosen",
                          "fallback_fired", "stop"}


def test_bad_events(tmp_path):
    with pytest.raises(ValueError, match="event kind 'teleport'"):
        Event("teleport", 1)
    with pytest.raises(ValueError, match="step -1"):
        Event("stop", -1)
    (tmp_path / "e.jsonl").write_text('{"kind": "stop", "step": 1}\n{"kind": "x", "step": 2}\n')
    with pytest.raises(ValueError, match="e.jsonl line 2: not an event"):
        read_events(tmp_path / "e.jsonl")
