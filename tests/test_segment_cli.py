"""``roomseg segment`` CONTRACT: labels.npy (int32, same shape, 0 = no room) and labels.png (16-bit ids, as a
run's episode; the picture is overlay.png); --gt writes scores."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from roomseg_jax.cli import main as roomseg


@pytest.fixture(scope="module")
def map_files(tmp_path_factory):
    """An ipa-style PNG of two rooms with a door (free 255, walls 0, outside 205) and its GT image."""
    d = tmp_path_factory.mktemp("maps")
    gray = np.full((86, 169), 205, np.uint8)
    gray[3:83, 3:166] = 255
    gray[:, 83:86] = 0
    gray[34:52, 83:86] = 255  # door
    gt = gray.copy()
    gt[gt < 255] = 0
    gt[34:52, 84] = 0  # the annotator's line across the door
    cv2.imwrite(str(d / "two.png"), gray)
    cv2.imwrite(str(d / "two_gt_segmentation.png"), gt)
    return d / "two.png", d / "two_gt_segmentation.png", gray


@pytest.mark.parametrize("method", ["morphological", "distance", "voronoi", "passages"])
def test_segment_writes_labels(method, map_files, tmp_path):
    m, _, gray = map_files
    assert roomseg(["segment", "--method", method, "--map", str(m), "--out", str(tmp_path)]) == 0
    labels = np.load(tmp_path / "labels.npy")
    assert labels.dtype == np.int32 and labels.shape == gray.shape
    assert not labels[gray < 250].any() and labels.max() >= 1
    png = cv2.imread(str(tmp_path / "labels.png"), cv2.IMREAD_UNCHANGED)   # a run's: 16-bit room ids
    assert png.dtype == np.uint16 and (png == labels).all()
    overlay = cv2.imread(str(tmp_path / "overlay.png"), cv2.IMREAD_COLOR)   # the picture
    assert overlay.shape[0] >= gray.shape[0] and overlay.shape[1] >= gray.shape[1]


def test_segment_with_gt_prints_and_writes_scores(map_files, tmp_path, capsys):
    m, gt, _ = map_files
    assert roomseg(["segment", "--method", "voronoi", "--map", str(m), "--gt", str(gt), "--out", str(tmp_path)]) == 0
    scores = json.loads((tmp_path / "metrics.json").read_text())
    assert scores["n_rooms"] == 2 and scores["precision"] > 0.95 and scores["recall"] > 0.95
    assert "precision=" in capsys.readouterr().out


def test_segment_param_override(map_files, tmp_path):
    m, _, _ = map_files
    assert roomseg(["segment", "--method", "morphological", "--map", str(m), "--out", str(tmp_path),
                    "--param", "upper_m2=10"]) == 0
    assert np.load(tmp_path / "labels.npy").max() == 2  # the whole 32 m^2 map is no longer one room


def test_segment_errors_are_clear(map_files, tmp_path, capsys):
    m, _, _ = map_files
    assert roomseg(["segment", "--method", "voronoi", "--map", str(tmp_path / "nope.png"), "--out", str(tmp_path)]) == 2
    assert "--map " in (err := capsys.readouterr().err) and "nope.png: no such file" in err
    assert roomseg(["segment", "--method", "voronoi", "--map", str(m), "--out", str(tmp_path), "--param", "x"]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        roomseg(["segment", "--method", "kmeans", "--map", str(m), "--out", str(tmp_path)])
