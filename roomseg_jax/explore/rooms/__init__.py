"""Rooms: the topology map (paper Sec. III-C: nodes, door edges, loop / escape checks, merging),
passages (room boundaries without a door, beyond the paper), a room node split at its passages,
regions too small to be a room merged into a neighbour, and an episode's final rooms."""

from roomseg_jax.explore.rooms.final import final_labels, final_rooms
from roomseg_jax.explore.rooms.passages import Passage, PassageParams, split_region
from roomseg_jax.explore.rooms.small_rooms import merge_small_rooms
from roomseg_jax.explore.rooms.split import merge_online, split_current, split_rooms
from roomseg_jax.explore.rooms.topology import EXPLORED, EXPLORING, UNEXPLORED, TopologyMap, UpdateResult

__all__ = ["final_labels", "final_rooms", "Passage", "PassageParams", "split_region", "merge_small_rooms",
           "merge_online", "split_current", "split_rooms", "EXPLORED", "EXPLORING", "UNEXPLORED", "TopologyMap",
           "UpdateResult"]
