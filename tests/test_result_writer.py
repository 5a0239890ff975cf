"""The one writer of a segmentation result (``export.writer``): the files of a run's episode, labels in
the input's grid and frame, ``rooms.json`` in metres and cells, boundaries found between the rooms."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml

from roomseg_jax import api
from roomseg_jax.export.writer import RESULT_FILES
from roomseg_jax.maps import GridMap


def two_rooms(scale: int = 1) -> np.ndarray:
    """bool free map at 5 cm / scale: rooms of 2.5 x 2.9 m and 2.4 x 2.9 m, a 0.9 m door between."""
    f = np.zeros((62 * scale, 104 * scale), bool)
    f[2 * scale:60 * scale, 2 * scale:102 * scale] = True
    f[:, 51 * scale:53 * scale] = False
    f[22 * scale:40 * scale, 51 * scale:53 * scale] = True
    return f


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    m = GridMap(two_rooms(2), 0.025, origin_xy=(10.0, -5.0), source="two")
    seg = api.segment(m, "distance")
    out = tmp_path_factory.mktemp("seg")
    return m, seg, out, api.write(seg, out)


def test_door_constants_are_the_extrusion_rule():
    from roomseg_jax.export.describe import DOOR_WIDTH_M
    from roomseg_jax.sim.maps_io import DOOR_MAX_M, DOOR_MIN_M
    assert DOOR_WIDTH_M == (DOOR_MIN_M, DOOR_MAX_M)


def test_file_set(written):
    _, _, out, files = written
    assert sorted(files) == sorted(RESULT_FILES)


def test_labels_keep_the_input_grid_and_frame(written):
    m, seg, out, _ = written
    labels = np.load(out / "labels.npy")
    assert labels.shape == m.shape and (labels == seg.labels).all()
    assert (cv2.imread(str(out / "labels.png"), cv2.IMREAD_UNCHANGED) == labels).all()
    meta = yaml.safe_load((out / "labels.yaml").read_text())
    assert meta["resolution"] == 0.025 and meta["origin"][:2] == [10.0, -5.0]
    assert (np.load(out / "map_free.npy") == m.free).all()


def test_rooms_and_the_door_between_them(written):
    m, seg, _, _ = written
    assert [r.id for r in seg.rooms] == [1, 2]
    (door,) = seg.boundaries
    assert door.kind == "door" and door.rooms == (1, 2) and door.width_m == pytest.approx(0.9, abs=0.1)
    assert np.allclose(sorted(door.ends[:, 0]), [22 * 2, 40 * 2], atol=3)    # the opening's rows (input cells)
    for r, wp in zip((1, 2), door.waypoints):
        assert seg.labels[int(wp[0]), int(wp[1])] == r
    for r in seg.rooms:
        assert seg.labels[int(r.centre[0]), int(r.centre[1])] == r.id       # a reachable centre
        assert r.neighbours == ((2,) if r.id == 1 else (1,))
    assert sorted(seg.graph.edges()) == [(1, 2)]


def test_no_boundary_through_a_wall():
    f = two_rooms()
    f[22:40, 51:53] = False                     # no door: the rooms only face each other across a wall
    lab = np.zeros(f.shape, np.int32)
    lab[f] = 1
    lab[:, 53:][f[:, 53:]] = 2
    from roomseg_jax.export.describe import describe
    rooms, bounds = describe(lab, f, 0.05)
    assert bounds == [] and all(r.neighbours == () for r in rooms)


def test_rooms_json_metres_and_cells_agree(written):
    m, seg, out, _ = written
    rec = json.loads((out / "rooms.json").read_text())
    assert rec["resolution"] == 0.025 and rec["origin"] == [10.0, -5.0] and rec["shape"] == list(m.shape)
    run_room_keys = {"id", "area_m2", "centroid", "bbox", "polygon", "neighbours"}   # explore.run.outputs.rooms_json
    run_door_keys = {"id", "kind", "ends", "waypoints", "width_m", "rooms"}
    for r in rec["rooms"]:
        assert run_room_keys <= set(r)
        for key in ("centroid", "centre", "polygon"):
            assert np.allclose(m.to_xy(r[f"{key}_cells"]), r[key], atol=1e-3)
        r0, c0, r1, c1 = r["bbox_cells"]
        assert np.allclose(r["bbox"], [*m.to_xy((r1, c0)), *m.to_xy((r0, c1))])
    for d in rec["doors"]:
        assert run_door_keys <= set(d)
        assert np.allclose(m.to_xy(d["ends_cells"]), d["ends"], atol=1e-3)
        assert np.allclose(m.to_xy(d["waypoints_cells"]), d["waypoints"], atol=1e-3)
    topo = json.loads((out / "topology.json").read_text())
    assert [n["id"] for n in topo["nodes"]] == [1, 2] and topo["links"][0]["kind"] == "door"


def test_segment_command_reads_a_yaml_and_writes_the_result(tmp_path, capsys):
    """The issue's first complaint: ``segment --map map.yaml`` was refused."""
    from roomseg_jax.cli import main as roomseg
    img = np.where(two_rooms(), 254, 0).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "m.pgm"), img)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [1.0, 2.0, 0.0]\n")
    assert roomseg(["segment", "--method", "passages", "--map", str(tmp_path / "m.yaml"),
                    "--out", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted((*RESULT_FILES, "run_manifest.json"))
    assert yaml.safe_load((tmp_path / "out" / "labels.yaml").read_text())["origin"][:2] == [1.0, 2.0]
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["n_rooms_found"] == 2


def test_same_files_as_a_run_episode_on_real_maps(tmp_path):
    """On two development maps: the files ``segment`` writes are a run episode's result files
    (tests/test_runner.py's list) plus rooms.geojson."""
    from roomseg_jax.shared_data import ipa_maps_dir, missing_message
    root = ipa_maps_dir()
    if root is None:
        pytest.skip(missing_message())
    run_files = {"labels.npy", "labels.png", "labels.yaml", "topology.json", "metrics.json", "rooms.json",
                 "overlay.png", "map_free.npy"}
    for name in ("lab_ipa", "office_a"):
        out = tmp_path / name
        seg = api.segment(api.load_map(root / f"{name}.png"), "morphological")
        assert set(api.write(seg, out)) == run_files | {"rooms.geojson"}
        assert len(seg.boundaries) >= len(seg.rooms) - 1    # connected buildings: a tree's edges at least


def test_segment_command_passages_at_2_5_cm(tmp_path):
    """The issue: ``segment --method passages`` refused every resolution but 5 cm."""
    from roomseg_jax.cli import main as roomseg
    cv2.imwrite(str(tmp_path / "fine.png"), np.where(two_rooms(2), 255, 0).astype(np.uint8))
    assert roomseg(["segment", "--method", "passages", "--map", str(tmp_path / "fine.png"), "--resolution", "0.025",
                    "--out", str(tmp_path / "out")]) == 0
    labels = np.load(tmp_path / "out" / "labels.npy")
    assert labels.shape == two_rooms(2).shape and labels.max() == 2
    assert yaml.safe_load((tmp_path / "out" / "labels.yaml").read_text())["resolution"] == 0.025
