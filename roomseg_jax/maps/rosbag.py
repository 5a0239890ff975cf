"""``nav_msgs/OccupancyGrid`` maps from ROS 1 (``.bag``) and ROS 2 (a bag folder, sqlite3 or mcap)
bags, read with the pure-Python ``rosbags`` package (the optional extra ``ros``; no ROS install).

Spec ``BAG[:TOPIC[@TIME]]``: TOPIC defaults to the bag's one OccupancyGrid topic (``/map`` where there
are several); TIME (seconds, the bag's clock) picks the last message recorded at or before it; by
default the last message of the topic, the finished map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roomseg_jax.maps.occupancy import grid_rows

GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
BAG_SUFFIXES = (".bag", ".db3", ".mcap")


@dataclass(frozen=True)
class BagGrid:
    """One OccupancyGrid message: ``values`` int8[H, W] (project row order), ``resolution`` m / cell,
    ``origin_xy`` metres, the ``topic`` and its record time ``stamp_s`` (seconds)."""

    values: np.ndarray
    resolution: float
    origin_xy: tuple[float, float]
    topic: str
    stamp_s: float


def is_bag(path) -> bool:
    """A ROS 1 bag file, a ROS 2 bag folder (``metadata.yaml``) or a ROS 2 storage file."""
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").is_file()) or (p.is_file() and p.suffix.lower() in BAG_SUFFIXES)


def split_spec(spec: str) -> tuple[str, str | None, float | None]:
    """``BAG[:TOPIC[@TIME]]`` -> (bag path, topic or None, time in seconds or None)."""
    path, _, rest = spec.partition(":")
    topic, _, when = rest.partition("@")
    t = None
    if when:
        try:
            t = float(when)
        except ValueError:
            raise ValueError(f"{spec}: time {when!r} is not a number of seconds (BAG[:TOPIC[@TIME]])") from None
    return path, topic or None, t


def _reader(path: Path):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        raise ValueError(f"{path}: reading ROS bags needs the 'rosbags' package: pip install -e '.[ros]'") from e
    bag = path.parent if path.suffix.lower() in (".db3", ".mcap") else path
    return AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def read_grid(path, topic: str | None = None, time_s: float | None = None, max_cells: int | None = None) -> BagGrid:
    """The OccupancyGrid of bag ``path`` (see the module docstring). ValueError naming the bag for no
    OccupancyGrid topic, an unknown or ambiguous topic, no message at ``time_s``, a rotated origin or a
    grid over ``max_cells``."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    with _reader(path) as reader:
        grids = sorted({c.topic for c in reader.connections if c.msgtype == GRID_TYPE})
        if not grids:
            raise ValueError(f"{path}: no {GRID_TYPE} topic in the bag (topics: "
                             f"{', '.join(sorted({c.topic for c in reader.connections})) or 'none'})")
        if topic is None:
            topic = grids[0] if len(grids) == 1 else "/map" if "/map" in grids else None
            if topic is None:
                raise ValueError(f"{path}: several OccupancyGrid topics ({', '.join(grids)}); name one: BAG:TOPIC")
        elif topic not in grids:
            raise ValueError(f"{path}: no OccupancyGrid topic {topic!r}; expected one of {', '.join(grids)}")
        conns = [c for c in reader.connections if c.topic == topic]
        chosen = None
        for conn, stamp, raw in reader.messages(connections=conns):
            if time_s is None or stamp <= time_s * 1e9:
                if chosen is None or stamp >= chosen[1]:
                    chosen = (conn, stamp, raw)
        if chosen is None:
            raise ValueError(f"{path}: topic {topic} has no message at or before {time_s} s")
        conn, stamp, raw = chosen
        msg = reader.deserialize(raw, conn.msgtype)
    info = msg.info
    q = info.origin.orientation
    if abs(q.z) > 1e-6 or abs(q.x) > 1e-6 or abs(q.y) > 1e-6:
        raise ValueError(f"{path}: {topic} origin is rotated (quaternion z={q.z:.4f}); only axis-aligned maps "
                         "are supported")
    h, w = int(info.height), int(info.width)
    if max_cells is not None and h * w > max_cells:
        raise ValueError(f"{path}: {topic} is {w} x {h} = {w * h:,} cells, over the cap of {max_cells:,}")
    values = grid_rows(msg.data, h, w, f"{path} {topic}")
    return BagGrid(values, float(info.resolution), (float(info.origin.position.x), float(info.origin.position.y)),
                   topic, stamp / 1e9)


__all__ = ["BagGrid", "GRID_TYPE", "is_bag", "split_spec", "read_grid"]
