"""Exploration baselines WFD and FFD (Keidar & Kaminka, AAMAS 2012), as goal selectors of the runner.

Both implement the explorer's goal-selection protocol (``roomseg_jax.explore.types.GoalSelector``:
``walls(ctx)`` then ``select(ctx, region, frontier, dist, recompute) -> Goal``), so they share the
world, the mapping, the batched wavefront and the planner with the paper's method; only the choice
of the next frontier differs:

- **WFD** (wavefront frontier detection): no virtual walls, so the runner's wavefront from the robot
  covers the whole known free space and its frontier is every reachable frontier of the map. The
  frontier cells are clustered (DBSCAN, the explorer's ``FrontierParams``) and the goal is the
  cluster with the lowest cost: ``rank="cost"`` uses the same cost as ours
  (w_dist x geodesic distance - w_size x cluster size), ``rank="nearest"`` the geodesic distance only.
- **FFD** (fast frontier detection): frontiers are taken from the latest scan only -- frontier cells
  next to a cell first observed in this scan. The older frontiers are kept as FFD's frontier database
  (cells that are still frontiers); the robot falls back on them only when the latest scan yields no
  frontier cluster.

A goal the robot got no closer to during its rollout (geodesic distance down by less than one
forward step, and not within ``blacklist_radius`` cells), or a spot chosen again right after the
robot reached it (its frontier cannot be observed), gets its neighbourhood blacklisted; the episode is done when no frontier cluster is left. (Ours
blacklists every goal at once, which suits a room-bounded search; over the whole map it would
hide the frontiers at doors the robot has passed by and end the episode early.) A frontier explorer finds no rooms itself: its
``labels(maps)`` are the connected components of the free space it saw, or, with
``segmenter="voronoi"`` (or another offline method), that segmenter run on the map it built.

Plugging in: ``BatchRunner(..., selector_factory=lambda spec, shape: make_selector("wfd",
spec.start[:2], shape, config.frontier))`` (``roomseg run --method wfd|ffd`` does this).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from roomseg_jax.baselines.offline import get_segmenter
from roomseg_jax.explore.policy import frontiers as fr
from roomseg_jax.explore.types import Goal, GoalKind, ScanContext
from roomseg_jax.morphology import dilate_square
from roomseg_jax.sim.scene import CELL_M

__all__ = ["WFDSelector", "FFDSelector", "SELECTORS", "make_selector", "free_components"]

RANKS = ("cost", "nearest")
MIN_PROGRESS_CELLS = 5.0  # one forward step (0.25 m): a goal the robot got no closer to is unreachable


def free_components(free) -> np.ndarray:
    """int32[H, W]: the 8-connected components of ``free`` bool[H, W], numbered 1..N, 0 elsewhere: the
    labels of an explorer that finds no rooms (WFD / FFD without a segmenter, the learned baseline)."""
    lab, _ = ndimage.label(np.asarray(free, bool), structure=np.ones((3, 3), bool))
    return lab.astype(np.int32)


def _ranking_params(params: fr.FrontierParams, rank: str) -> fr.FrontierParams:
    if rank not in RANKS:
        raise ValueError(f"rank must be one of {RANKS}, got {rank!r}")
    return params if rank == "cost" else dataclasses.replace(params, w_size=0.0)


class WFDSelector:
    """Wavefront frontier detection over the whole known map (one episode; implements GoalSelector)."""

    topo = None                  # no topology map: the output labels come from :meth:`labels`
    last_kept: list[int] = []    # doors are never kept (a frontier explorer ignores them)

    def __init__(self, start_rc, shape: tuple[int, int], params: fr.FrontierParams = fr.FrontierParams(),
                 rank: str = "cost", segmenter: str | None = None, cell_m: float = CELL_M, stop=None):
        self.stop = stop   # issue 40: ``explore.policy.reachable_unknown.StopCheck`` before "done" (None: no check)
        if segmenter is not None:
            get_segmenter(segmenter)  # refuse an unknown name now, not at the episode's end
        self.segmenter, self.cell_m = segmenter, cell_m
        self.params = params
        self._rank_params = _ranking_params(params, rank)
        self.blacklist = np.zeros(shape, bool)  # cells around failed frontier goals
        self.last_goal: np.ndarray | None = None  # float[2] (row, col) of the previous goal
        self.last_goal_dist = np.inf               # its geodesic distance (cells) when it was chosen
        self.history: list[Goal] = []

    def walls(self, ctx: ScanContext) -> np.ndarray:
        """No virtual walls: the wavefront may cross every door."""
        return np.zeros(ctx.free.shape, bool)

    def _goal_from(self, frontier: np.ndarray, dist: np.ndarray):
        return fr.frontier_goal(frontier, dist, self._rank_params, ignore=self.blacklist)

    def _best(self, candidates, dist):
        """The goal of the first candidate frontier mask that yields one, or None."""
        return next((g for g in (self._goal_from(f, dist) for f in candidates) if g is not None), None)

    def _best_or_rim(self, ctx: ScanContext, region, candidates, dist):
        """(goal, distances): :meth:`_best`, else the explorer's fallback (``frontiers.rim_goal``) on the
        whole known region: the same world and the same rule to stop as ours."""
        goal = self._best(candidates, dist)
        if goal is not None or region is None:   # no region (a caller with frontiers only): no rim
            return goal, dist
        blocked = fr.wavefront_inputs(ctx.free, ctx.obstacle, ctx.explored, self.walls(ctx),
                                      self.params.wave_inflate_cells)[1]
        return fr.rim_goal(np.asarray(region, bool), blocked, ctx.explored, dist, self._goal_from, self.params)

    def _near(self, a, b) -> bool:
        return float(np.hypot(*(np.asarray(a, np.float64) - b))) <= self.params.blacklist_radius

    def _choose(self, ctx: ScanContext, region, candidates, dist: np.ndarray):
        """Best goal over the candidate frontier masks (first non-empty wins), with the blacklist rules."""
        reached = False
        if self.last_goal is not None:
            reached = self._near(ctx.robot_rc, self.last_goal)
            # inf - inf is nan: no progress either
            progress = self.last_goal_dist - fr.goal_distance(dist, region, self.last_goal)
            if not reached and not progress >= MIN_PROGRESS_CELLS:  # the robot got no closer: unreachable
                fr.blacklist_disk(self.blacklist, self.last_goal, self.params.blacklist_radius)
        goal, dist = self._best_or_rim(ctx, region, candidates, dist)
        if goal is not None and reached and self._near(goal, self.last_goal):
            fr.blacklist_disk(self.blacklist, goal, self.params.blacklist_radius)  # reached, yet still a frontier
            goal, dist = self._best_or_rim(ctx, region, candidates, dist)
        if goal is None and self.stop is not None:   # issue 40: "done" only when the map-wide check agrees
            goal = self.stop.goal(ctx.explored, ctx.obstacle, ctx.robot_rc)
        self.last_goal = None if goal is None else np.asarray(goal, np.float64)
        self.last_goal_dist = np.inf if goal is None else float(dist[int(goal[0]), int(goal[1])])
        result = Goal(GoalKind.DONE) if goal is None else Goal(GoalKind.FRONTIER, self.last_goal)
        self.history.append(result)
        return result

    def select(self, ctx: ScanContext, region, frontier, dist, recompute=None) -> Goal:
        return self._choose(ctx, region, [np.asarray(frontier, bool)], np.asarray(dist))

    def report(self, goal: Goal, reached: bool) -> None:
        """Nothing to do: a missed goal is judged at the next select (progress toward it)."""

    def labels(self, maps: dict) -> np.ndarray:
        """int32[H, W] rooms of the episode's own map (``maps["free"]`` bool[H, W]), 0 = none."""
        free = np.asarray(maps["free"], bool)
        if self.segmenter is not None:
            return get_segmenter(self.segmenter)(free, self.cell_m)
        return free_components(free)


class FFDSelector(WFDSelector):
    """Fast frontier detection: goals from the latest scan's frontiers first, the frontier database second."""

    def __init__(self, start_rc, shape: tuple[int, int], params: fr.FrontierParams = fr.FrontierParams(),
                 rank: str = "cost", segmenter: str | None = None, cell_m: float = CELL_M, stop=None):
        super().__init__(start_rc, shape, params, rank, segmenter, cell_m, stop)
        self.seen_before = np.zeros(shape, bool)  # explored cells up to the previous scan

    def latest_frontier(self, ctx: ScanContext, frontier: np.ndarray) -> np.ndarray:
        """bool[H, W] frontier cells 8-adjacent to (or inside) the cells first observed in this scan."""
        new = np.asarray(ctx.explored, bool) & ~self.seen_before
        near_new = dilate_square(new, 1)
        return frontier & near_new

    def select(self, ctx: ScanContext, region, frontier, dist, recompute=None) -> Goal:
        frontier = np.asarray(frontier, bool)
        # the latest scan's frontiers first; nothing there: the frontier database (all still open)
        goal = self._choose(ctx, region, [self.latest_frontier(ctx, frontier), frontier], np.asarray(dist))
        self.seen_before = np.asarray(ctx.explored, bool).copy()
        return goal


SELECTORS = {"wfd": WFDSelector, "ffd": FFDSelector}


def make_selector(method: str, start_rc, shape, params: fr.FrontierParams = fr.FrontierParams(), **kw):
    """A fresh per-episode selector for ``method`` in {"wfd", "ffd"}."""
    if method not in SELECTORS:
        raise ValueError(f"unknown exploration baseline {method!r}; expected one of {sorted(SELECTORS)}")
    return SELECTORS[method](start_rc, shape, params, **kw)
