"""The room-by-room policy (paper Sec. III-D: escape, keep exploring, next room, done), the
within-room exploration it asks for goals (Sec. III-B: bounded wavefront, frontier clusters, cost)
and a room's last look (the view goal)."""

from roomseg_jax.explore.policy.frontiers import FrontierParams, room_regions, robot_distances
from roomseg_jax.explore.policy.room_policy import PolicyParams, RoomPolicy, decide
from roomseg_jax.explore.policy.views import view_goal

__all__ = ["FrontierParams", "room_regions", "robot_distances", "PolicyParams", "RoomPolicy", "decide",
           "view_goal"]
