"""The map-wide stop check (issue 40): never-observed space that a scan from a pose the robot can
reach would see, judged on the robot's own map as a whole, independent of rooms, doors and clusters.

Why: the room rules see only what a room's wavefront, frontier clusters and rims claim. A start room
whose one exit is a gap in its corner beside a wall end, seen from inside as a sliver of corridor
floor, closed with no door and no cluster there; the topology held nothing else and the episode
ended "all rooms explored" at 2.6 % coverage. This check looks at the whole map before an episode
may say so (the policy's last fallback, ``room_policy.RoomPolicy``; WFD / FFD's "done",
``baselines/exploration.py``), and before a room closes, at its own mouth cells (issue 40 item 2).

The model, on the robot's map (bool[H, W] each; cells of 5 cm):

1. *Reachable poses*: cells seen free (``explored & ~obstacle``) off the obstacles grown by the
   planner's tightest inflation (the disk fits), 8-connected to the robot's cell.
2. *Sight*: the seen-free cells within ``sight_cells`` steps of a reachable pose through seen-free
   cells (a geodesic bound: a pose sees a short way past the floor it stands beside, round no wall).
3. *Enterable unknown*: never-observed, non-obstacle cells that the robot disk could reach if every
   never-observed cell were free (the cells off the grown obstacles, 8-connected to the robot, as the
   planner plans through unknown space). Why: the exterior of a building, or the inside of a
   furniture block, is never-observed space behind a wall whose depth points left a hole of a few
   cells; through such a hole a scan sees nothing, and the robot cannot pass it. A gap wider than
   the robot (the sliver exit) lets the robot through, so the space behind it is enterable.
4. *Mouths*: enterable unknown cells 8-adjacent to the sight cells (and, with ``within``, inside
   that mask). Each 8-connected component of never-observed non-obstacle cells that holds a mouth is
   one *patch*; its cells are its enterable ones.
5. A patch counts only when it holds at least ``min_cells`` cells and a 360-degree scan from its
   *view pose* (the reachable cell nearest its mouth) sees at least ``min_cells`` of them
   (``views.visible_counts``: rays over the robot's obstacles, never-observed cells transparent,
   out to the sensor's range). That is the documented tolerance: enterable unknown space that no
   scan from the nearest reachable pose would reveal ``min_cells`` cells of (0.5 m2 by default) does
   not stop an episode, e.g. a corner a table leg hides.

The caller keeps the view poses it already drove to (``tried``); a patch whose view pose lies in it
is reported (left), not driven to again, so every episode ends.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from roomseg_jax.explore.policy import views
from roomseg_jax.explore.policy.frontiers import blacklist_disk
from roomseg_jax.morphology import cells as grid_cells, dilate_square
from roomseg_jax.sim.scene import CELL_M

_EIGHT = np.ones((3, 3), bool)


@dataclasses.dataclass(frozen=True)
class Patch:
    """One patch of never-observed space in view of a reachable pose (cells unless named)."""

    pose: np.ndarray      # float[2] (row, col) cell centre: the reachable cell nearest its mouth
    mouth: np.ndarray     # float[2] (row, col): the centroid of its mouth cells
    cells: int            # its never-observed cells (within the map)
    visible: int          # of them, the cells a scan from ``pose`` would see

    @property
    def area_m2(self) -> float:
        return self.cells * CELL_M ** 2


def reachable_poses(explored: np.ndarray, obstacle: np.ndarray, robot_rc, inflate_cells: int,
                    through_unknown: bool = False) -> np.ndarray:
    """bool[H, W]: the seen-free cells (``explored & ~obstacle``) off ``obstacle`` grown by
    ``inflate_cells`` (the robot disk fits there), 8-connected to the robot's cell ``robot_rc``
    (row, col); the robot's own 3 x 3 cells count as free of the inflation (it stands there). All
    False when the robot's cell is not seen free. ``through_unknown``: never-observed cells count as
    free too (the planner's optimistic map)."""
    seen_free = explored & ~obstacle
    free = ~obstacle if through_unknown else seen_free
    trav = free & ~dilate_square(obstacle, inflate_cells)
    h, w = trav.shape
    r, c = int(robot_rc[0]), int(robot_rc[1])
    if not (0 <= r < h and 0 <= c < w):
        return np.zeros_like(trav)
    trav[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] |= seen_free[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
    lab, _ = ndimage.label(trav, structure=_EIGHT)
    return lab == lab[r, c] if lab[r, c] else np.zeros_like(trav)


def visible_unknown(explored: np.ndarray, obstacle: np.ndarray, robot_rc, *, inflate_cells: int,
                    sight_cells: int, min_cells: int, range_cells: float, n_rays: int,
                    within: np.ndarray | None = None) -> list[Patch]:
    """The patches of never-observed space that a scan from a reachable pose would see (module
    docstring), nearest the robot first (straight line to the view pose). ``explored`` /
    ``obstacle`` bool[H, W]: the robot's map, cropped to the map (a batch's padding of unknown cells
    would join every patch at the edge); ``within`` bool[H, W] (optional): only mouths inside it
    (a room's own rim)."""
    explored, obstacle = np.asarray(explored, bool), np.asarray(obstacle, bool)
    reach = reachable_poses(explored, obstacle, robot_rc, inflate_cells)
    if not reach.any():
        return []
    seen_free = explored & ~obstacle
    sight = ndimage.binary_dilation(reach, _EIGHT, iterations=sight_cells, mask=seen_free) | reach
    unknown = ~explored & ~obstacle
    enter = unknown & reachable_poses(explored, obstacle, robot_rc, inflate_cells, through_unknown=True)
    mouth = enter & dilate_square(sight, 1)
    if within is not None:
        mouth &= within
    if not mouth.any():
        return []
    lab, n = ndimage.label(unknown, structure=_EIGHT)
    lab[~enter] = 0   # a patch's cells: its enterable ones
    size = np.bincount(lab.ravel(), minlength=n + 1)
    ids = np.unique(lab[mouth])
    ids = ids[(ids > 0) & (size[ids] >= min_cells)]
    out = []
    pad = int(np.ceil(range_cells)) + 1
    h, w = explored.shape
    for i in ids:
        m = mouth & (lab == i)
        mc = grid_cells(m)
        lo = np.maximum(mc.min(0) - sight_cells - 2, 0)
        hi = np.minimum(mc.max(0) + sight_cells + 3, (h, w))
        win = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        cand = grid_cells(reach[win])
        if len(cand) == 0:
            continue
        d = ndimage.distance_transform_edt(~m[win])[cand[:, 0], cand[:, 1]]
        pose = cand[int(np.argmin(d))] + lo
        # the scan from the view pose, on a window of the sensor's range around it
        vlo = np.maximum(pose - pad, 0)
        vhi = np.minimum(pose + pad + 1, (h, w))
        vwin = (slice(vlo[0], vhi[0]), slice(vlo[1], vhi[1]))
        seen = int(views.visible_counts(obstacle[vwin], lab[vwin] == i, (pose - vlo)[None], range_cells, n_rays)[0])
        if seen < min_cells:
            continue
        out.append(Patch(pose=pose.astype(np.float64) + 0.5, mouth=mc.mean(0), cells=int(size[i]), visible=seen))
    robot = np.asarray(robot_rc, np.float64)
    return sorted(out, key=lambda p: float(np.hypot(*(p.pose - robot))))


class StopCheck:
    """One episode's map-wide stop check: the view poses already driven to (``tried``), how often each
    goal fired, and the patches left when the episode ends. Used by ``room_policy.RoomPolicy`` (the last
    fallback before "done", and a room's mouth goal before it closes) and by WFD / FFD ("done").

    ``shape``: the (padded) grid; ``extent`` (rows, cols): the map inside it, the only part looked at
    (the same patches whatever the batch); ``tried_radius``: cells around a view pose driven to whose
    patches are not driven to again; the rest as :func:`visible_unknown`."""

    def __init__(self, shape, extent, *, inflate_cells: int, sight_cells: int, min_cells: int,
                 range_cells: float, n_rays: int, tried_radius: int):
        self.tried = np.zeros(tuple(shape), bool)
        self.extent = (int(extent[0]), int(extent[1]))
        self.kw = dict(inflate_cells=int(inflate_cells), sight_cells=int(sight_cells), min_cells=int(min_cells),
                       range_cells=float(range_cells), n_rays=int(n_rays))
        self.tried_radius = int(tried_radius)
        self.fired = 0          # global fallback goals issued (``metrics.json`` ``stop_fallbacks``)
        self.mouth_goals = 0    # room mouth goals issued (``metrics.json`` ``mouth_goals``)
        self.left: list[Patch] = []   # the patches the last map-wide check left (every view pose tried)

    @classmethod
    def from_config(cls, config, shape, extent) -> "StopCheck":
        """The check with a run's ``roomseg_jax.config.Config``: the planner's tightest inflation, the
        sensor's range, ``policy.stop_*``."""
        p = config.policy
        return cls(shape, extent, inflate_cells=min(config.nav.plan_inflate_cells, config.nav.tight_inflate_cells),
                   sight_cells=p.stop_sight_cells, min_cells=p.stop_min_cells,
                   range_cells=config.sensor_range_cells, n_rays=p.view_rays,
                   tried_radius=config.frontier.blacklist_radius)

    def _patches(self, explored, obstacle, robot_rc, within=None) -> list[Patch]:
        on_map = (slice(0, self.extent[0]), slice(0, self.extent[1]))
        within = None if within is None else np.asarray(within, bool)[on_map]
        return visible_unknown(np.asarray(explored, bool)[on_map], np.asarray(obstacle, bool)[on_map],
                               robot_rc, within=within, **self.kw)

    def _take(self, patches: list[Patch]) -> np.ndarray | None:
        fresh = [p for p in patches if not self.tried[int(p.pose[0]), int(p.pose[1])]]
        if not fresh:
            return None
        blacklist_disk(self.tried, fresh[0].pose, self.tried_radius)
        return fresh[0].pose

    def goal(self, explored, obstacle, robot_rc) -> np.ndarray | None:
        """float[2] the view pose of the nearest patch not tried yet (one fallback fired), or None:
        then ``left`` holds the patches still in view (each tried once) for the episode's report."""
        patches = self._patches(explored, obstacle, robot_rc)
        pose = self._take(patches)
        self.left = [] if pose is not None else patches
        self.fired += pose is not None
        return pose

    def mouth_goal(self, explored, obstacle, robot_rc, region, walls) -> np.ndarray | None:
        """float[2] the view pose of the nearest patch not tried yet whose mouth touches ``region``
        bool[H, W] (a room about to close: its exit seen only as a sliver), or None. ``walls``
        bool[H, W]: the known doors, which block like obstacles (the pose stays on the room's side)."""
        blocked = np.asarray(obstacle, bool) | walls
        pose = self._take(self._patches(explored, blocked, robot_rc, within=dilate_square(region, 1) & ~walls))
        self.mouth_goals += pose is not None
        return pose

    def report(self, to_xy) -> tuple[list[dict], float]:
        """(``unexplored_left``: per patch left its area (m2), the cells a scan from its view pose
        sees (m2), the mouth and the view pose in map metres (``to_xy(rc) -> [x, y]``); their total m2)."""
        rows = [dict(unobserved_m2=round(p.area_m2, 3), visible_m2=round(p.visible * CELL_M ** 2, 3),
                     mouth=[round(float(v), 3) for v in to_xy(p.mouth)],
                     view_pose=[round(float(v), 3) for v in to_xy(p.pose)]) for p in self.left]
        return rows, float(sum(p.area_m2 for p in self.left))


def left_of(selector) -> list[Patch]:
    """The patches a selector's last map-wide check left (none for a selector without the check)."""
    stop = getattr(selector, "stop", None)
    return stop.left if stop is not None else []


def metrics_of(selector, to_xy) -> dict:
    """An episode's ``metrics.json`` fields of the check (none for a selector without it):
    ``stop_fallbacks`` (global fallback goals issued), ``mouth_goals``, ``unexplored_left`` (what
    :meth:`StopCheck.report` gives) and ``unexplored_left_m2``."""
    stop = getattr(selector, "stop", None)
    if stop is None:
        return {}
    rows, total = stop.report(to_xy)
    return dict(stop_fallbacks=int(stop.fired), mouth_goals=int(stop.mouth_goals), unexplored_left=rows,
                unexplored_left_m2=round(total, 3))
