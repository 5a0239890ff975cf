"""``runner``: the batch runner's bookkeeping (paper Sec. IV: episodes, budgets; ``explore.run.runner``)."""

from __future__ import annotations

import dataclasses

from roomseg_jax.config.key import check, key

DOOR_SOURCES = ("detector", "rays", "gt", "none")   # explore.doors.sources implements each


@dataclasses.dataclass(frozen=True)
class RunnerParams:
    """The batch runner's bookkeeping: door source, step budgets, rollout cadence, batch compaction."""

    door_source: str = key("detector", "'detector' (the paper) | 'rays' | 'gt' (oracle, for tests) | 'none'",
                           choices=DOOR_SOURCES)
    step_budget: int | None = key(None, "steps per episode; null: steps_per_m2 x the free area", lo=1)
    steps_per_m2: float = key(20.0, "steps per m2 of free area (1000 steps for a ~50 m2 home)", lo=0.0, hi=1e6)
    min_budget: int = key(300, "the least step budget", lo=0)
    frontier_goal_steps: int = key(20, "steps per frontier goal (the authors' 20)", lo=1)
    rollout_cap: int = key(40, "steps one rollout may run before the host looks again", lo=1)
    wake_fraction: float = key(0.25, "a rollout ends once this share of the live agents waits for the host",
                               lo=0.0, lo_open=True, hi=1.0)
    max_idle: int = key(8, "goals in a row without a move -> 'stuck'", lo=1)
    max_unmoved: int = key(32, "goals in a row without a move, reached ones too -> 'stuck' (a policy cycling "
                           "in place)", lo=1)
    label_grow_cells: int = key(1, "final labels take this ring of obstacle cells (depth points spill ~1 cell)",
                                lo=0)
    min_room_m2: float = key(1.0, "final label regions under this area (m2) merge into a neighbour (0: keep all)",
                             lo=0.0, hi=1e6)
    video: bool = key(False, "write episode_<k>/replay.mp4: map, pose, doors, rooms per scan (explore/run/replay.py)")
    gt_door_range_cells: float = key(70.0, "gt doors: seen once their middle is explored and this near (cells)",
                                     lo=0.0, hi=1e6)
    compact: bool = key(True, "shrink the device batch as its episodes end (same results, less waste)")
    compact_min: int = key(8, "never below this many slots: each new batch size compiles the rollout once", lo=1)
    size_buckets: int = key(8, "grids padded to a size ladder of this many steps per doubling (0: off), so maps "
                            "of many sizes share compiled programs; outputs identical", lo=0)
    devices: int = key(0, "local JAX devices the batch is sharded over (0: all, at most one per episode; 1: no "
                       "sharding; explore/run/sharding.py); outputs identical", lo=0)

    def __post_init__(self):
        check(self)
