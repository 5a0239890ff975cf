"""The run's bookkeeping, beside the loop (as brax's wrappers sit beside an environment): what
``BatchRunner.run`` records while it runs, none of which a decision reads back.

- :class:`RunMeters`: the run's seconds per phase, its counters and the compile meter
  (``BatchRunner.time_split``);
- per episode, after a rollout (:func:`record_rollout`: steps and trajectory), after its goal
  ended (:func:`record_goal_outcome`: the idle and unmoved counts that ``Episode.termination``
  bounds) and after a scan (:func:`record_scan`: the coverage series and, with ``runner.video``,
  a replay frame);
- per episode, its event log (:class:`EpisodeEvents`, ``events.jsonl``): one callback its selector
  and topology map call as rooms, doors and goals arise.
"""

from __future__ import annotations

import contextlib
import functools
import time
from typing import Sequence

import numpy as np

from roomseg_jax import compile_cache
from roomseg_jax.explore import navigate as nv
from roomseg_jax.explore.run import outputs as out_io
from roomseg_jax.explore.run import replay
from roomseg_jax.explore.run.episode import Episode
from roomseg_jax.explore.types import MapFrame
from roomseg_jax.export.events import Event, EventLog


class RunMeters:
    """Seconds per phase (``timers``), counters (``counts``) and compile work (``compile``) of a runner.

    ``timers``: rollout (device: render + map + plan, scans included), wavefront (device), detector
    (door extraction incl. the detector), write (outputs) and host, which encloses the last three;
    ``counts``: agent_steps, slot_steps (rollout steps x device batch: agent_steps of it did work,
    the rest is waste), scans, rollouts, compactions; ``compile``: seconds tracing / lowering /
    compiling (or loading from the persistent cache) inside ``precompile`` and ``run``, from jax's
    monitoring events, part of the timers, not beside them; ``wall_s``: the last run's seconds."""

    def __init__(self):
        self.timers = dict(rollout=0.0, wavefront=0.0, detector=0.0, host=0.0, write=0.0)
        self.counts = dict(agent_steps=0, slot_steps=0, scans=0, rollouts=0, compactions=0)
        self.compile = dict(seconds=0.0, programs=0, hits=0, written=0)
        self.wall_s = 0.0

    @contextlib.contextmanager
    def timed(self, phase: str):
        """Adds the seconds of the ``with`` block to ``timers[phase]``."""
        t = time.perf_counter()
        try:
            yield
        finally:
            self.timers[phase] += time.perf_counter() - t

    @contextlib.contextmanager
    def compiling(self):
        """Adds the compile work of the ``with`` block (``compile_cache.meter``) to ``compile``."""
        snap = compile_cache.meter().snapshot()
        try:
            yield
        finally:
            for k, v in compile_cache.meter().since(snap).items():
                self.compile[k] += v

    def split(self) -> dict:
        """The time split of ``BatchRunner.time_split``: host without the phases it encloses."""
        t = dict(self.timers)
        t["host"] = t["host"] - t["wavefront"] - t["detector"] - t["write"]
        return dict(timers={k: round(v, 3) for k, v in t.items()}, counts=dict(self.counts),
                    wall_s=round(self.wall_s, 3), compile=dict(self.compile, seconds=round(self.compile["seconds"], 3)))


def metered(method):
    """A method of an object with ``meters`` (:class:`RunMeters`) whose compile work it counts."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self.meters.compiling():
            return method(self, *args, **kwargs)
    return wrapper


def record_rollout(live: Sequence[Episode], nav, trace: dict) -> int:
    """Each live episode's steps and trajectory (its cell after every forward move) after a rollout
    (``nav``: its ``NavState``; ``trace``: its actions and poses per step); returns the agent-steps."""
    n = int(trace["n_steps"])
    moves = np.asarray(nav.moves)
    acts, poses = np.asarray(trace["actions"])[:n], np.asarray(trace["poses"])[:n]
    for e in live:
        e.steps += int(moves[e.slot])
        fwd = acts[:, e.slot] == nv.FORWARD
        e.trajectory.extend(poses[fwd, e.slot, :2].round(2).tolist())
    return int(moves[[e.slot for e in live]].sum())


def record_goal_outcome(e: Episode, reached: bool, goal_moves: int) -> None:
    """The idle count (goals in a row neither reached nor moved toward) and the unmoved count (goals
    in a row without a move) of an episode whose goal just ended."""
    still = goal_moves == 0
    e.idle = e.idle + 1 if (still and not reached) else 0
    e.unmoved = e.unmoved + 1 if still else 0


def record_scan(e: Episode, maps: dict, pose: np.ndarray, crop: tuple[int, int], video: bool) -> None:
    """After a scan: the episode's coverage point and, with ``video``, a replay frame (reads only;
    ``episode.finish`` writes the video)."""
    e.record_coverage(maps["explored"])
    if video:
        replay.record(e, maps, pose, crop)


class EpisodeEvents:
    """One episode's event log (``export.events``) and the callback its selector and topology map get:
    ``events(kind, rc=None, **fields)`` appends an ``Event`` stamped with the episode's steps so far,
    ``rc`` (row, col) cells given in map metres (``frame``). The log is written live into the
    episode's temp folder (``outputs.events_path``: a killed run leaves it there, a resumed one starts
    it anew) and renamed with it (``episode.finish``, :meth:`write`)."""

    def __init__(self, ep: Episode, frame: MapFrame, out):
        self._ep, self._frame = ep, frame
        self._log = EventLog(out_io.events_path(out, ep.spec.k), mode="w")

    def __call__(self, kind: str, rc=None, **fields) -> None:
        xy = None if rc is None else tuple(self._frame.to_xy(rc))
        self._log.emit(Event(kind, step=self._ep.steps, episode=self._ep.spec.k, xy=xy, **fields))

    def attach(self, selector) -> None:
        """Hands the callback to ``selector`` and its topology map (if it has one); the start room
        is the first room entered."""
        selector.emit = self
        topo = getattr(selector, "topo", None)
        if topo is not None:
            topo.emit = self
            self("room_entered", room=topo.current, rc=topo.graph.nodes[topo.current]["seed"])

    def write(self, path) -> None:
        self._log.write(path)
