"""One episode's host record: its step budget, coverage curve, termination and finished outputs.

Steps: every environment action of an agent counts (moves and the turns of a scan). An episode ends
when its selector says done: "all rooms explored", or "rooms left" when its selector reports rooms
it leaves unfinished (``policy.RoomPolicy.rooms_left``: rooms it could not reach, or with unobserved
space behind their doors after a revisit); at its step budget ("step budget"); or "stuck": after
``max_idle`` goals in a row neither reached nor moved toward, or ``max_unmoved`` goals in a row
without a move whether reached or not (a goal reached where the robot stands spends no step, so a
policy that keeps choosing such goals would otherwise never reach its budget). Whatever the
reason, ``metrics.json`` lists the rooms left (``rooms_left``, ``rooms_left_detail``: each one's doors and the unobserved area behind them).
With a ground truth, ``metrics.json`` scores the final rooms (``precision``, ``recall``) and the
same episode's rooms bounded by doors only, passages left out (``door_only_precision``,
``door_only_recall``: the paper's segmentation).
Budget default: ``steps_per_m2`` x the scene's free area (1000 steps for ~50 m2), at least
``min_budget``. Coverage counts the explored cells of
the passable component the robot starts in. Results are written as each episode ends
(``outputs.write_episode``: temp folder, then rename), with the built map's free space as
``map_free.npy`` in the labels' frame.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from roomseg_jax.explore.policy import reachable_unknown
from roomseg_jax.explore.rooms import small_rooms
from roomseg_jax.explore.rooms.final import final_rooms
from roomseg_jax.explore.run import outputs as out_io
from roomseg_jax.explore.types import Goal, GoalKind, SceneInfo
from roomseg_jax.sim.scene import CELL_M

TERMINATIONS = ("all rooms explored", "rooms left", "unexplored space left", "step budget", "stuck")


@dataclasses.dataclass
class Episode:
    """The runner's record of one running episode (``spec``: its ``types.EpisodeSpec``)."""

    spec: Any
    slot: int                  # its index in the current device batch
    budget: int                # step budget
    selector: Any              # its ``types.GoalSelector``
    explorable: np.ndarray     # bool[H, W] coverage denominator (:func:`explorable_from`)
    steps: int = 0
    idle: int = 0              # goals in a row without a move, not reached
    unmoved: int = 0           # goals in a row without a move, reached or not
    done: bool = False
    goal: Goal | None = None
    trajectory: list = dataclasses.field(default_factory=list)  # (row, col) after every forward move
    coverage: list = dataclasses.field(default_factory=list)    # (steps, ratio, area m2) after every scan
    replay: Any = None         # ``replay.Replay`` when ``runner.video`` is on (frames after every scan)
    events: Any = None         # ``bookkeeping.EpisodeEvents``: its events.jsonl (None: no log)

    def record_coverage(self, explored: np.ndarray) -> None:
        seen = int((explored & self.explorable).sum())
        self.coverage.append((self.steps, seen / max(int(self.explorable.sum()), 1), seen * CELL_M ** 2))

    def termination(self, goal: Goal, max_idle: int, max_unmoved: int | None = None) -> str | None:
        """Why the episode ends after this scan's ``goal``, or None while it goes on
        (``max_unmoved`` None: no bound on goals reached in place)."""
        if goal.kind == GoalKind.DONE:
            if rooms_left_of(self.selector):
                return "rooms left"
            # issue 40: never-observed space a reachable pose sees, left after every fallback
            return "unexplored space left" if reachable_unknown.left_of(self.selector) else "all rooms explored"
        if self.steps >= self.budget:
            return "step budget"
        if self.idle >= max_idle or (max_unmoved is not None and self.unmoved >= max_unmoved):
            return "stuck"
        return None


def rooms_left_of(selector) -> list[dict]:
    """The rooms a selector reports it leaves unfinished (``rooms_left()``; none for a selector
    without rooms, e.g. the WFD / FFD baselines)."""
    fn = getattr(selector, "rooms_left", None)
    return fn() if callable(fn) else []


def left_report(ep: "Episode", explored: np.ndarray, frame, door_thickness: int) -> tuple[list[dict], float]:
    """(``rooms_left_detail``, unobserved m2 behind them all) of a finished episode: per room left its
    node, why, its doors (ends and the room-side waypoint in map metres, width) and the unobserved area
    behind them (m2): the cells of the explorable component (``ep.explorable``, the true map) that the
    room's anchors reach with every known door a wall, not observed (``explored`` bool[H, W]); rooms
    whose areas join (a door not found between them) count once in the total."""
    topo = ep.selector.topo
    left = rooms_left_of(ep.selector)
    if not left or topo is None:
        return [], 0.0
    walls = topo.door_walls(explored.shape, door_thickness)
    lab, _ = ndimage.label(ep.explorable & ~walls, structure=np.ones((3, 3), bool))
    unseen = ep.explorable & ~explored
    total = np.zeros(explored.shape, bool)
    out = []
    for room in left:
        n = room["node"]
        ids = set()
        for a in topo.anchors(n):
            r, c = int(a[0]), int(a[1])
            win = lab[max(r - 2, 0):r + 3, max(c - 2, 0):c + 3]   # an anchor on a door's wall line
            ids.update(int(v) for v in np.unique(win[win > 0]))
        area = np.isin(lab, sorted(ids)) & unseen if ids else np.zeros_like(unseen)
        total |= area
        doors = []
        for k in room["doors"]:
            d = topo.doors[k]
            wp = [w for kk, w in topo.entries(n) if kk == k]
            doors.append(dict(door=k, ends=[frame.to_xy(e) for e in d.ends],
                              waypoint=frame.to_xy(wp[0]) if wp else None, width_m=round(d.width_cells * CELL_M, 3)))
        out.append(dict(node=n, reason=room["reason"], doors=doors,
                        unobserved_m2=round(float(area.sum()) * CELL_M ** 2, 3)))
    return out, float(total.sum()) * CELL_M ** 2


def step_budget(passable: np.ndarray, runner_params) -> int:
    """Steps an episode on ``passable`` bool[H, W] may take (``config.RunnerParams``)."""
    if runner_params.step_budget is not None:
        return int(runner_params.step_budget)
    area = float(passable.sum()) * CELL_M * CELL_M
    return max(runner_params.min_budget, int(round(runner_params.steps_per_m2 * area)))


def explorable_from(passable: np.ndarray, start_rc: np.ndarray) -> np.ndarray:
    """bool[H, W]: passable cells 8-connected to the start (coverage denominator)."""
    lab, _ = ndimage.label(passable, structure=np.ones((3, 3), bool))
    r, c = int(start_rc[0]), int(start_rc[1])
    return lab == lab[r, c] if lab[r, c] > 0 else passable


def finish(ep: Episode, m: dict, reason: str, info: SceneInfo, config, out: Path, wall_s: float) -> dict:
    """Writes episode ``ep``'s outputs from its final map ``m`` (free / obstacle / explored / wall
    bool[H, W]) and returns its metrics. ``config``: the run's ``roomseg_jax.config.Config``."""
    rows, cols = info.crop
    topo = ep.selector.topo
    # what was left, on the topology as explored (before the outputs add anything to it)
    left, left_m2 = left_report(ep, m["explored"], info.frame, config.frontier.door_thickness)
    if topo is not None:   # the final rooms, and the paper's (doors only) where passages cut them
        labels, door_rooms = final_rooms(topo, m, info.crop, info.fill, info.frame.resolution, config,
                                         door_only=info.gt is not None)
    else:   # a selector without rooms labels the map itself; specks under runner.min_room_m2 merged all the same
        labels = small_rooms.merge_small_rooms(ep.selector.labels(m)[:rows, :cols], config.runner.min_room_m2,
                                               info.frame.resolution)
        door_rooms = None
    metrics = dict(episode=ep.spec.k, scene=info.name, start=[float(x) for x in ep.spec.start],
                   steps=ep.steps, termination=reason, wall_s=wall_s,
                   n_rooms_found=int(len(np.unique(labels[labels > 0]))))
    expl = ep.explorable
    cov = float((m["explored"] & expl).sum()) / max(int(expl.sum()), 1)
    metrics.update(coverage_ratio=cov, coverage_m2=float((m["explored"] & expl).sum()) * CELL_M ** 2)
    if topo is not None:   # a selector without rooms (WFD / FFD) has none to leave
        metrics.update(rooms_left=len(left), unobserved_m2_left=round(left_m2, 3), rooms_left_detail=left,
                       rooms_reopened=int(sum(getattr(ep.selector, "reopened", {}).values())))
    metrics.update(reachable_unknown.metrics_of(ep.selector, info.frame.to_xy))   # issue 40
    if info.gt is not None:
        from roomseg_jax.metrics import segmentation_scores
        s = segmentation_scores(labels, info.gt)
        metrics.update({k: float(s[k]) for k in ("precision", "recall", "precision_area", "recall_area")},
                       n_gt_rooms=int(s["n_rooms"]), n_segments=int(s["n_segments"]))
        if topo is not None:   # the same episode scored with the paper's rooms (doors only)
            d = s if door_rooms is None else segmentation_scores(door_rooms, info.gt)
            metrics.update({f"door_only_{k}": float(d[k]) for k in ("precision", "recall", "precision_area",
                                                                    "recall_area", "n_segments")})
    files = {"metrics.json": metrics,
             "trajectory.json": dict(rc=np.asarray(ep.trajectory, np.float32).round(2).tolist()),
             "coverage.json": dict(steps=[c[0] for c in ep.coverage], ratio=[c[1] for c in ep.coverage],
                                   area_m2=[c[2] for c in ep.coverage])}
    if topo is not None:
        files["topology.json"] = out_io.topology_json(topo, info.frame)
        files["rooms.json"] = out_io.rooms_json(labels, topo, info.frame)
        try:
            from roomseg_jax import viz
            files["overlay.png"] = viz.overlay(labels, m["free"][:rows, :cols], m["obstacle"][:rows, :cols],
                                               topo, np.asarray(ep.trajectory))
        except Exception as e:  # a picture must never lose an episode's results
            metrics["overlay_error"] = repr(e)
    if ep.events is not None:  # the log ends on the stop, after the final rooms' cuts
        ep.events("stop", reason=reason, detail=dict(n_rooms_found=metrics["n_rooms_found"]))
        files["events.jsonl"] = ep.events
    if ep.replay is not None:  # the replay ends on the final rooms
        files["replay.mp4"] = ep.replay.closing(labels, topo)
    out_io.write_episode(out, ep.spec.k, files, labels, info.frame, map_free=m["free"][:rows, :cols])
    ep.done = True
    return metrics
