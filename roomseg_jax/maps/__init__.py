"""Maps from every format the project reads, as one record (``GridMap``) on the map's own grid.

``load_map(spec)`` reads an ipa PNG / PGM, a ROS map_server YAML, ``rose2:PNG[:gt=GT]``, an
OccupancyGrid ``.npy`` or a ROS 1 / ROS 2 bag (``BAG[:TOPIC[@TIME]]``); ``GridMap.working()`` is the
same map on the project's 5 cm grid and ``GridMap.to_input(labels)`` brings labels back. Importing
it imports no jax, and neither does reading a map, except a colour-per-room ground truth (read by
``sim.maps_io``'s rule) and ``GridMap.scene``.
"""

from roomseg_jax.maps.grid import WORKING_CELL_M, GridMap
from roomseg_jax.maps.load import load_map

__all__ = ["GridMap", "WORKING_CELL_M", "load_map"]
