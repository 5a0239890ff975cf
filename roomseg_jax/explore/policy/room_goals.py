"""The goals within a room (paper Sec. III-D, rule 2, and this project's additions): the best
frontier cluster off the blacklist, a missed goal judged by the progress toward it, the reachable
cell nearest a frontier the planner found no path to, and a room's last look (a view goal).

:class:`RoomGoals` is a part of :class:`room_policy.RoomPolicy` and reads its state: ``topo``,
``frontier_params``, ``policy_params``, ``blacklist``, ``extent``, ``reach_inflate_cells``,
``view_range_cells``, ``min_progress_cells``, ``_missed``, ``_goal_dist``, ``_views``.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.policy import views
from roomseg_jax.morphology import cells as grid_cells, dilate_square


class RoomGoals:
    """The within-room goal finders (a part of ``RoomPolicy``)."""

    def _judge_missed(self, dist, region) -> bool:
        """A frontier goal missed in its step budget is dropped (blacklisted) unless the robot got at
        least ``min_progress_cells`` closer to it (geodesically, ``frontiers.goal_distance`` on this
        scan's ``dist`` and ``region``, so a rim goal counts too): a far goal takes several budgets, but
        one the robot cannot approach (blocked on its map, or a frontier no path reaches) would
        otherwise be chosen again and again, the cluster's goal cell moving a little each time. Whether it
        dropped one."""
        if self._missed is None:
            return False
        g, self._missed = self._missed, None
        progress = self._goal_dist - fr.goal_distance(dist, region, g)
        if not progress >= self.min_progress_cells:   # inf - inf is nan: no progress either
            fr.blacklist_disk(self.blacklist, g, self.frontier_params.blacklist_radius)
            return True
        return False

    def _reachable(self, obstacle: np.ndarray, walls: np.ndarray, robot: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray) -> np.ndarray | None:
        """bool[h, w] on the window ``[lo, hi)``: the cells 8-connected to the robot's cell there, with
        ``obstacle`` bool[H, W] grown by the planner's tightest inflation and ``walls`` bool[H, W] (the
        known doors) blocked (a frontier goal's path stays in its room); None when the robot's cell is
        blocked all round."""
        win = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        walls = walls[win]
        trav = ~dilate_square(obstacle[win], self.reach_inflate_cells) & ~walls
        r, c = (np.asarray(robot, int) - lo).tolist()
        trav[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] |= ~walls[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
        lab, _ = ndimage.label(trav, structure=np.ones((3, 3), bool))
        return None if lab[r, c] == 0 else lab == lab[r, c]

    def _view_goal(self, obstacle: np.ndarray, walls: np.ndarray, explored: np.ndarray, region: np.ndarray,
                   robot: np.ndarray) -> np.ndarray | None:
        """float[2] the room's last look (``views.view_goal``): the reachable cell, off the blacklist,
        from which a scan would see at least ``view_min_cells`` never-observed cells of the room, at
        most ``view_max_per_room`` times a room; None otherwise. Why: a pocket behind furniture open
        only through a gap narrower than the robot has no frontier the wavefront reaches, yet a scan
        from the right cell sees through the gap. ``walls``: the known doors and this scan's."""
        node, r = self.topo.current, self.policy_params
        if self._views.get(node, 0) >= r.view_max_per_room or not region.any():
            return None
        on_map = (slice(0, self.extent[0]), slice(0, self.extent[1]))
        obstacle, walls, explored, region = obstacle[on_map], walls[on_map], explored[on_map], region[on_map]
        rc = grid_cells(region)
        reach_pad = int(np.ceil(self.view_range_cells)) + r.view_spacing_cells
        lo = np.maximum(np.minimum(rc.min(0), np.asarray(robot, int)) - reach_pad, 0)
        hi = np.minimum(np.maximum(rc.max(0), np.asarray(robot, int)) + reach_pad + 1, region.shape)
        part = self._reachable(obstacle, walls, robot, lo, hi)
        if part is None:
            return None
        reach = np.zeros(region.shape, bool)
        reach[lo[0]:hi[0], lo[1]:hi[1]] = part
        # the view stands in the room's region (seen free): the reach alone runs on through unknown cells
        reach &= region & ~self.blacklist[on_map]
        got = views.view_goal(region, obstacle | walls, explored, reach, robot, min_cells=r.view_min_cells,
                              range_cells=self.view_range_cells, n_rays=r.view_rays,
                              spacing=r.view_spacing_cells, pad=reach_pad,
                              near_share=r.view_near_share, max_cells=r.view_max_pocket_cells)
        if got is None:
            return None
        self._views[node] = self._views.get(node, 0) + 1
        return got[0]

    def _approach(self, obstacle: np.ndarray, walls: np.ndarray, target: np.ndarray, robot: np.ndarray,
                  margin: int = 40) -> np.ndarray | None:
        """float[2] the cell nearest ``target`` (a frontier goal the planner found no path to: the robot
        did not move) among those the robot can drive to in its room, or None when none is at least
        ``blacklist_radius`` cells nearer ``target`` than the robot. Why: the host's wavefront inflates
        obstacles by ``frontier.wave_inflate_cells`` (one cell), the planner by the robot's radius, so a
        frontier seen through a gap the robot does not fit through is chosen and then dropped
        untried; seen from the gap, the space behind it often is observed whole. Reachable:
        8-connected to the robot's cell on a window around both (``margin`` cells beyond their box),
        ``obstacle`` bool[H, W] grown by the planner's tightest inflation, ``walls`` bool[H, W] (the
        known doors) blocked: a frontier goal's path stays in its room."""
        shape = obstacle.shape
        lo = np.maximum(np.floor(np.minimum(robot, target)).astype(int) - margin, 0)
        hi = np.minimum(np.ceil(np.maximum(robot, target)).astype(int) + margin + 1, shape)
        reach = self._reachable(obstacle, walls, robot, lo, hi)
        if reach is None:
            return None
        cells = grid_cells(reach)
        d = np.hypot(*(cells + lo - target).T)
        i = int(np.argmin(d))
        if d[i] > np.hypot(*(robot - target)) - self.frontier_params.blacklist_radius:
            return None
        return (cells[i] + lo).astype(np.float64) + 0.5

    def _frontier_goal(self, frontier, dist, robot_rc, tries: int = 4):
        """The best frontier goal not already within ``blacklist_radius`` of the robot: the robot has
        just scanned from here, so a frontier that close is one this spot cannot clear (occluded);
        driving zero steps and scanning again would only spend a scan's 12 turns before
        :meth:`report` blacklists it anyway."""
        for _ in range(tries):
            goal_rc = fr.frontier_goal(frontier, dist, self.frontier_params, ignore=self.blacklist)
            if goal_rc is None or np.hypot(*(goal_rc - robot_rc)) > self.frontier_params.blacklist_radius:
                return goal_rc
            fr.blacklist_disk(self.blacklist, goal_rc, self.frontier_params.blacklist_radius)
        return fr.frontier_goal(frontier, dist, self.frontier_params, ignore=self.blacklist)
