"""ROS bags: a nav_msgs/OccupancyGrid written by the test with rosbags (ROS 1 and ROS 2) reads as the
same map as map_saver's PGM + YAML of it, and segments to the same labels."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")
import cv2  # noqa: E402

from roomseg_jax.maps import load_map  # noqa: E402

ORIGIN = (-3.25, 1.5)
RES = 0.05


def two_rooms() -> np.ndarray:
    """int8[H, W] OccupancyGrid values in the project's row order: two rooms and a door, walls 100,
    the outside unknown (-1), a few cells of middling occupancy (40: unknown to map_server too)."""
    v = np.full((60, 110), -1, np.int8)
    v[4:56, 4:106] = 0
    v[4:56, [3, 106]] = 100
    v[[3, 56], 3:107] = 100
    v[:, 54:57] = 100
    v[24:40, 54:57] = 0          # a 0.8 m door
    v[10:12, 20:22] = 40
    return v


def _msg(typestore, values, stamp_s):
    T = typestore.types
    h, w = values.shape
    stamp = T["builtin_interfaces/msg/Time"](sec=int(stamp_s), nanosec=0)
    ros1 = "seq" in T["std_msgs/msg/Header"].__dataclass_fields__
    header = T["std_msgs/msg/Header"](**({"seq": 0} if ros1 else {}), stamp=stamp, frame_id="map")
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=ORIGIN[0], y=ORIGIN[1], z=0.0),
                                        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    info = T["nav_msgs/msg/MapMetaData"](map_load_time=header.stamp, resolution=RES, width=w, height=h, origin=pose)
    # OccupancyGrid rows start at the origin (the bottom row of the picture)
    return T["nav_msgs/msg/OccupancyGrid"](header=header, info=info, data=np.flipud(values).ravel().astype(np.int8))


def write_bag(path, version: int, grids, topic="/map"):
    """A bag holding ``grids`` [(values, stamp seconds)] on ``topic``."""
    from rosbags.typesys import Stores, get_typestore
    msgtype = "nav_msgs/msg/OccupancyGrid"
    if version == 1:
        from rosbags.rosbag1 import Writer
        ts = get_typestore(Stores.ROS1_NOETIC)
        with Writer(path) as w:
            conn = w.add_connection(topic, msgtype, typestore=ts)
            for values, t in grids:
                w.write(conn, int(t * 1e9), ts.serialize_ros1(_msg(ts, values, t), msgtype))
    else:
        from rosbags.rosbag2 import Writer
        ts = get_typestore(Stores.ROS2_HUMBLE)
        with Writer(path, version=9) as w:
            conn = w.add_connection(topic, msgtype, typestore=ts)
            for values, t in grids:
                w.write(conn, int(t * 1e9), ts.serialize_cdr(_msg(ts, values, t), msgtype))
    return path


def write_map_saver(folder, values):
    """map_saver's files of an OccupancyGrid: PGM (254 free, 0 occupied, 205 unknown) + YAML."""
    img = np.full(values.shape, 205, np.uint8)
    img[(values >= 0) & (values <= 19)] = 254
    img[values >= 65] = 0
    cv2.imwrite(str(folder / "saved.pgm"), img)
    (folder / "saved.yaml").write_text(f"image: saved.pgm\nresolution: {RES}\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\n"
                                       "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return folder / "saved.yaml"


@pytest.mark.parametrize("version", [1, 2])
def test_bag_reads_as_its_map_saver_files(tmp_path, version):
    values = two_rooms()
    bag = write_bag(tmp_path / ("m.bag" if version == 1 else "m2"), version, [(values, 10.0)])
    from_bag = load_map(str(bag))
    from_yaml = load_map(write_map_saver(tmp_path, values))
    assert from_bag.kind == "bag" and from_bag.resolution == pytest.approx(RES)
    assert from_bag.origin_xy == pytest.approx(ORIGIN) and from_yaml.origin_xy == pytest.approx(ORIGIN)
    assert (from_bag.free == from_yaml.free).all() and (from_bag.free == (values == 0)).all()
    assert (from_bag.obstacle == (values == 100)).all()


def test_bag_labels_equal_pgm_yaml_labels(tmp_path):
    from roomseg_jax import api
    values = two_rooms()
    bag = write_bag(tmp_path / "m2", 2, [(values, 10.0)])
    a = api.segment(str(bag), method="distance")
    b = api.segment(str(write_map_saver(tmp_path, values)), method="distance")
    assert len(a.rooms) == 2 and (a.labels == b.labels).all()


def test_last_message_by_default_and_time_picks_earlier(tmp_path):
    first, last = two_rooms(), two_rooms()
    last[24:40, 54:57] = 100                        # the door closed in the later map
    bag = write_bag(tmp_path / "m.bag", 1, [(first, 5.0), (last, 9.0)])
    assert not load_map(str(bag)).free[30, 55]
    assert load_map(f"{bag}:/map@6").free[30, 55]
    with pytest.raises(ValueError, match="no message at or before 1"):
        load_map(f"{bag}:/map@1")


def test_bag_errors_name_the_problem(tmp_path):
    bag = write_bag(tmp_path / "m.bag", 1, [(two_rooms(), 1.0)], topic="/slam/map")
    with pytest.raises(ValueError, match=r"no OccupancyGrid topic '/map'; expected one of /slam/map"):
        load_map(f"{bag}:/map")
    with pytest.raises(ValueError, match="time 'soon' is not a number"):
        load_map(f"{bag}:/slam/map@soon")
    with pytest.raises(ValueError, match="over the cap"):
        load_map(str(bag), max_cells=100)
    assert load_map(str(bag)).shape == two_rooms().shape     # its one grid topic by default


def test_segment_command_reads_a_bag(tmp_path, capsys):
    from roomseg_jax.cli import main as roomseg
    bag = write_bag(tmp_path / "m.bag", 1, [(two_rooms(), 3.0)])
    assert roomseg(["segment", "--method", "distance", "--map", f"{bag}:/map", "--out", str(tmp_path / "o")]) == 0
    import yaml
    assert yaml.safe_load((tmp_path / "o" / "labels.yaml").read_text())["origin"][:2] == list(ORIGIN)
    assert roomseg(["segment", "--method", "distance", "--map", f"{bag}:/scan", "--out", str(tmp_path / "o")]) == 2
    assert "no OccupancyGrid topic '/scan'" in capsys.readouterr().err
