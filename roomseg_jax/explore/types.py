"""The explorer's shared records and protocols: doors, goals, what a selector sees, scenes, episodes.

Everything the runner, the door sources, the selectors (``policy.RoomPolicy``, the WFD / FFD
baselines) and the outputs exchange is declared here, so that each of those modules depends on this
one and not on each other. Geometry is in cells, ``(row, col)``; metres only in the written outputs.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, Protocol, Sequence

import jax
import numpy as np

from roomseg_jax.sim.scene import CELL_M


@dataclasses.dataclass(frozen=True)
class Door:
    """One door (paper Sec. III-A), the same record from extraction to the topology map and outputs.

    ``p``, ``q`` float[2]: the jamb end points (row, col) cells; ``waypoints`` float[2, 2]: one free
    cell on each side of the door line; ``width_m``: |p - q| in metres; ``score``: detector score near
    the door (1.0 where no detector was asked); ``source``: "rays" | "vision" | "fused" | "gt" |
    "passage"; ``kind``: "door" (a door frame, paper Sec. III-A) or "passage" (a cut across a
    narrowing of free space with no door, ``explore.rooms.passages``).
    Extraction works in float32; the door sources hand the topology float64 copies (``as_float64``).
    """

    p: np.ndarray
    q: np.ndarray
    waypoints: np.ndarray
    width_m: float | None = None
    score: float = 1.0
    source: str = "gt"
    kind: str = "door"

    def __post_init__(self):
        if self.width_m is None:
            object.__setattr__(self, "width_m", float(np.hypot(*(np.asarray(self.q) - np.asarray(self.p))) * CELL_M))

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.p + self.q)

    @property
    def ends(self) -> np.ndarray:
        """float64[2, 2]: ``p`` and ``q`` stacked."""
        return np.stack([self.p, self.q]).astype(np.float64)

    @property
    def width_cells(self) -> float:
        return float(np.linalg.norm(self.ends[0] - self.ends[1]))

    def as_float64(self) -> "Door":
        return dataclasses.replace(self, p=np.asarray(self.p, np.float64), q=np.asarray(self.q, np.float64),
                                   waypoints=np.asarray(self.waypoints, np.float64))


@dataclasses.dataclass(frozen=True)
class MapFrame:
    """map_server frame of a grid: ``origin_xy`` (metres) is the lower-left corner of cell (H-1, 0)."""

    height: int
    width: int
    resolution: float = CELL_M
    origin_xy: tuple[float, float] = (0.0, 0.0)

    def to_xy(self, rc) -> list[float]:
        """(row, col) cells (continuous, row 0 at the top) -> [x, y] metres."""
        return [round(float(self.origin_xy[0] + rc[1] * self.resolution), 4),
                round(float(self.origin_xy[1] + (self.height - rc[0]) * self.resolution), 4)]


class GoalKind(str, enum.Enum):
    FRONTIER = "frontier"    # keep exploring the current room
    ESCAPE = "escape"        # robot left the room through a door: go back
    NEXT_ROOM = "next_room"  # current room finished: go to the next room's entry waypoint
    DONE = "done"            # every room explored


@dataclasses.dataclass(frozen=True)
class Goal:
    kind: GoalKind
    target_rc: np.ndarray | None = None   # float[2] (row, col) cells; None for DONE
    waypoints: tuple = ()                 # float[2] each: the route's door waypoints (NEXT_ROOM)
    node: int = -1                        # topology node the goal belongs to (-1: none)
    radius_cells: float | None = None     # success radius (cells); None: the kind's (``NavParams``)


@dataclasses.dataclass
class ScanContext:
    """What a selector sees of one episode after a scan (host NumPy arrays, the agent's own map)."""

    free: np.ndarray        # bool[H, W] seen free and not obstacle
    obstacle: np.ndarray    # bool[H, W] obstacle (25-150 cm band) incl. collision marks
    explored: np.ndarray    # bool[H, W] any observation
    robot_rc: np.ndarray    # float[2] (row, col) cells
    new_doors: Sequence[Door] = ()   # doors extracted from this scan (cells)
    step: int = 0                     # agent steps so far
    wall: np.ndarray | None = None    # bool[H, W] wall-only map (upper band, no furniture); None: not given
    tall: np.ndarray | None = None    # bool[H, W] what reaches the ceiling (walls, no furniture); None: not given


class Recompute(Protocol):
    """This scan's bounded wavefront for one episode, with other walls (``run.wavefront.EpisodeWavefront``)."""

    def __call__(self, walls: np.ndarray, seed_rc: Sequence[float] | None = None,
                 distances: bool = False) -> tuple[np.ndarray, ...]:
        """(region, frontier) bool[H, W] of the episode's map with ``walls`` bool[H, W], from the robot
        or from the cell ``seed_rc`` (row, col); with ``distances``, (region, frontier, dist float[H, W])."""


class GoalSelector(Protocol):
    """Per-episode goal selection, asked by the runner after every scan (``policy`` module docstring).

    ``topo``: the episode's ``TopologyMap`` (None for a selector that finds no rooms; its
    ``labels(maps)`` give the output then); ``last_kept``: indices into the last ``ctx.new_doors``
    that the selector kept (its door source does not offer those again)."""

    topo: Any
    last_kept: list[int]

    def walls(self, ctx: ScanContext) -> np.ndarray:
        """bool[H, W] virtual walls for this scan's wavefront."""

    def select(self, ctx: ScanContext, region: np.ndarray, frontier: np.ndarray, dist: np.ndarray,
               recompute: Recompute) -> Goal:
        """Next goal. ``recompute`` reruns this scan's wavefront for the episode with other walls
        (:class:`Recompute`)."""

    def report(self, goal: Goal, reached: bool) -> None:
        """After the rollout toward ``goal``: whether the agent got within the success radius."""

    def labels(self, maps: dict) -> np.ndarray:
        """int32[H, W] rooms of a selector without a topology map (``topo is None``)."""


class EnvAdapter(Protocol):
    """What the runner needs from an environment (``roomseg_jax.sim.adapter.SimEnv`` wraps the world).

    ``view_shape`` (h, w) or None: the step returns the camera frames (needed by vision doors);
    ``cache_key``: hashable, equal for adapters whose jitted steps are the same (compiled once);
    ``batch_invariant``: an agent's step does not depend on its slot or the batch size (False
    turns batch compaction off); ``take(state, idx int[B'])``: the state of those slots."""

    view_shape: tuple[int, int] | None
    cache_key: Any
    batch_invariant: bool

    def select(self, scenes, indices: Sequence[int], shape=None) -> Any: ...  # one scene per slot, grids padded to >= shape (H, W)
    def reset(self, key, scenes, starts) -> Any: ...
    # jittable; (state, {"rgb", "depth"} or {}); with a view_shape also called with views bool[B] (the
    # agents whose rgb is kept: the others' may be zeros)
    def step(self, scenes, state, actions, views=None) -> tuple[Any, dict]: ...
    def pose(self, state): ...                                  # float32[B, 3], jittable
    def maps(self, state) -> dict: ...                          # free/obstacle/explored/wall bool[B, H, W], jittable
    def take(self, state, idx) -> Any: ...


class EnvAdapterBase:
    """Defaults of the optional ``EnvAdapter`` members: no views, compiled per adapter object,
    batch invariant, ``take`` indexes every leaf on its leading axis."""

    view_shape: tuple[int, int] | None = None
    batch_invariant: bool = True

    @property
    def cache_key(self):
        return id(self)

    def take(self, state, idx):
        return jax.tree.map(lambda x: x[idx], state)


@dataclasses.dataclass
class SceneInfo:
    """Host facts of one scene the runner needs (not the agent's knowledge)."""

    passable: np.ndarray      # bool[H, W] cells the robot may stand on
    gt: np.ndarray | None     # int32[H', W'] ground-truth room ids to score against (None: no scores)
    doors: np.ndarray         # float32[D, 4] (r0, c0, r1, c1) cells: the "gt" door source's boundaries
    frame: MapFrame           # map_server frame of the output labels
    crop: tuple[int, int]     # (rows, cols) of the input map inside the (padded) grid
    name: str = ""
    fill: str = "free"        # final.final_labels fill: "rooms" where the GT counts furniture as room


@dataclasses.dataclass
class EpisodeSpec:
    k: int                 # episode id (its output folder is episode_<k>)
    scene: int             # index into the scene list
    start: np.ndarray      # float32[3] (row, col, heading) cells / radians
