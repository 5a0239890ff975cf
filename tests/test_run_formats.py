"""``roomseg run`` reads every map format of the one loader (issue 42 item 1): a ROS bag explores to the
same episode as map_saver's YAML of it, a ROSE2 map with its colour ground truth is scored, ``.npy``
values and the robot-map modifiers go through the same check, and a bad spec is one line naming it."""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

pytest.importorskip("rosbags")

from test_rosbag import two_rooms, write_bag, write_map_saver  # noqa: E402

from roomseg_jax.cli import main as roomseg  # noqa: E402
from roomseg_jax.commands import _validate as V  # noqa: E402

RUN = ["--starts", "1", "--seed", "2", "--door-source", "rays", "--max-steps", "80"]


def _run(spec, out, *extra):
    return roomseg(["run", "--map", str(spec), "--out", str(out), *RUN, *extra])


def _args(spec, gt=None, seed=2):
    return argparse.Namespace(map=str(spec), gt=gt, furniture=None, seed=seed)


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    d = tmp_path_factory.mktemp("formats")
    values = two_rooms()
    np.save(d / "grid.npy", values)
    return dict(yaml=write_map_saver(d, values), bag=write_bag(d / "map.bag", 1, [(values, 5.0)]),
                npy=d / "grid.npy", folder=d)


def test_a_bag_explores_as_its_map_saver_yaml(maps, tmp_path):
    assert _run(maps["yaml"], tmp_path / "yaml") in (0, None)
    assert _run(maps["bag"], tmp_path / "bag") in (0, None)
    a, b = tmp_path / "yaml" / "episode_0", tmp_path / "bag" / "episode_0"
    assert np.array_equal(np.load(a / "labels.npy"), np.load(b / "labels.npy"))
    assert (a / "trajectory.json").read_text() == (b / "trajectory.json").read_text()
    # the bag's origin is the map frame of its outputs, as the YAML's
    assert (a / "labels.yaml").read_text() == (b / "labels.yaml").read_text()


def test_a_rose2_map_with_its_colour_ground_truth_is_scored(tmp_path):
    img = np.full((60, 110), 205, np.uint8)
    img[4:56, 4:106] = 254
    img[:, 54:57] = 0
    img[24:40, 54:57] = 254
    gt = np.zeros((60, 110, 3), np.uint8)
    gt[4:56, 4:54] = (0, 0, 200)
    gt[4:56, 57:106] = (0, 200, 0)
    cv2.imwrite(str(tmp_path / "rose.png"), img)
    cv2.imwrite(str(tmp_path / "rose_gt.png"), gt)
    assert _run(f"rose2:{tmp_path / 'rose.png'}:gt={tmp_path / 'rose_gt.png'}", tmp_path / "out") in (0, None)
    metrics = json.loads((tmp_path / "out" / "episode_0" / "metrics.json").read_text())
    assert metrics["n_gt_rooms"] == 2 and 0.0 <= metrics["precision"] <= 1.0


def test_npy_and_robot_modifiers_are_checked_and_fingerprinted(maps):
    clean = V.map_input(_args(maps["npy"]), cap=10 ** 7)
    robot = V.map_input(_args(f"{maps['npy']}:robot=1:seed=3"), cap=10 ** 7)
    assert clean.kind == robot.kind == "grid" and robot.modifiers == {"robot": 1, "seed": 3}
    assert clean.grid.free.shape == two_rooms().shape
    assert not np.array_equal(clean.grid.free, robot.grid.free)   # the robot-built map
    assert V.run_parts(clean, 1, 2, "ours") != V.run_parts(robot, 1, 2, "ours")
    # the same cells from another file are the same run; other cells are another
    other = maps["folder"] / "copy.npy"
    np.save(other, two_rooms())
    assert V.run_parts(V.map_input(_args(other), cap=10 ** 7), 1, 2, "ours") == V.run_parts(clean, 1, 2, "ours")
    changed = two_rooms()
    changed[30, 30] = 100
    np.save(other, changed)
    assert V.run_parts(V.map_input(_args(other), cap=10 ** 7), 1, 2, "ours") != V.run_parts(clean, 1, 2, "ours")


@pytest.mark.parametrize("spec, says", [("{d}/map.bag:/nope", "no OccupancyGrid topic '/nope'; expected one of /map"),
                                        ("{d}/bad.npy", "value 150 at row 30, col 30"),
                                        ("rose2:{d}/saved.pgm:gt={d}/no_gt.png", "no_gt.png")])
def test_a_bad_map_is_one_line_naming_the_problem(maps, tmp_path, capsys, spec, says):
    bad = two_rooms().astype(np.int16)
    bad[30, 30] = 150
    np.save(maps["folder"] / "bad.npy", bad)
    code = _run(spec.format(d=maps["folder"]), tmp_path / "out")
    err = capsys.readouterr().err.strip()
    assert code not in (0, None)
    assert len(err.splitlines()) == 1 and says in err and err.startswith("roomseg run: error: --map")
    assert not (tmp_path / "out").exists()
