"""An episode's event log, ``events.jsonl``: one JSON object a line, in the order the events happen
(the status stream explore_lite users ask for; a replay can caption its frames from it).

Record (``Event``): ``kind`` (one of :data:`KINDS`), ``step`` (the agent's steps so far), ``episode``,
and where they apply ``room`` (topology node id), ``door`` (door / passage id), ``xy`` (map-frame
metres), ``reason`` (why: a stop's termination, a fallback's name) and ``detail`` (a small mapping).
The writer (``EventLog``) appends a line per event and flushes it, so a killed run keeps the events
up to its last step; ``read_events`` reads a log back and refuses a line that is no event, naming
the file and line.

A run writes one per episode: the runner opens the log in the episode's temp folder
(``explore.run.bookkeeping.EpisodeEvents``) and hands its selector and topology map one callback;
``explore.run.episode.finish`` adds the stop and moves the log into the episode (:meth:`EventLog.write`).
The events are observation only: no decision reads them.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

KINDS = ("room_entered", "room_closed", "door_found", "passage_cut", "goal_chosen", "fallback_fired", "stop")


@dataclasses.dataclass(frozen=True)
class Event:
    kind: str
    step: int
    episode: int = 0
    room: int | None = None
    door: int | None = None
    xy: tuple[float, float] | None = None
    reason: str | None = None
    detail: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"event kind {self.kind!r}: expected one of {', '.join(KINDS)}")
        if int(self.step) < 0:
            raise ValueError(f"event step {self.step}: expected a step count >= 0")

    def to_json(self) -> dict:
        """The line's object: every field that is set (None and an empty detail left out)."""
        d = {k: v for k, v in dataclasses.asdict(self).items() if v is not None and v != {}}
        if "xy" in d:
            d["xy"] = [round(float(v), 4) for v in d["xy"]]
        return d


class EventLog:
    """Appends ``Event`` lines to ``path`` (created with its folder; ``mode="w"`` starts it again)."""

    def __init__(self, path, mode: str = "a"):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, mode, encoding="utf-8")

    def emit(self, event: Event) -> None:
        self._f.write(json.dumps(event.to_json(), sort_keys=True) + "\n")
        self._f.flush()

    def close(self) -> None:
        self._f.close()

    def write(self, path) -> None:
        """Closes the log and moves it to ``path`` (an episode's writer calls this for its file; the
        log already there stays)."""
        self.close()
        if Path(path).resolve() != self.path.resolve():
            os.replace(self.path, path)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_events(path) -> list[Event]:
    """The events of a log, in order. ValueError naming the file and line for a line that is not an event."""
    out = []
    for i, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            if "xy" in d:
                d["xy"] = tuple(d["xy"])
            out.append(Event(**d))
        except (ValueError, TypeError) as e:
            raise ValueError(f"{path} line {i}: not an event ({' '.join(str(e).split())})") from None
    return out


__all__ = ["KINDS", "Event", "EventLog", "read_events"]
