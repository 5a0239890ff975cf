"""One loader for every map format (``roomseg_jax.maps``): values, frames, resampling to the 5 cm
working grid and labels back, errors that name the problem."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

from roomseg_jax.maps import WORKING_CELL_M, GridMap, load_map
from roomseg_jax.maps.occupancy import cells


def plan(scale: int = 1) -> np.ndarray:
    """uint8 ipa-style map at 5 cm / scale: two rooms, a 0.9 m door, walls one cell thin at any scale."""
    g = np.zeros((60 * scale, 100 * scale), np.uint8)
    g[2 * scale:58 * scale, 2 * scale:98 * scale] = 255
    g[:, 50 * scale:50 * scale + 1] = 0                      # one cell thin
    g[20 * scale:38 * scale, 50 * scale:50 * scale + 1] = 255   # door
    return g


def test_working_cell_is_the_projects():
    from roomseg_jax.sim.scene import CELL_M
    assert WORKING_CELL_M == CELL_M


def test_ipa_png_with_gt_and_furniture(tmp_path):
    g = plan()
    cv2.imwrite(str(tmp_path / "m.png"), g)
    furn = g.copy()
    furn[10:14, 10:14] = 0
    cv2.imwrite(str(tmp_path / "f.png"), furn)
    m = load_map(tmp_path / "m.png", furniture=tmp_path / "f.png", gt=tmp_path / "m.png")
    assert m.kind == "ipa" and m.fill == "rooms" and m.resolution == WORKING_CELL_M
    assert (m.free == (g >= 250)).all() and m.furniture.sum() == 16 and m.gt.max() == 1
    assert m.working() is m


def test_yaml_origin_and_frame(tmp_path):
    cv2.imwrite(str(tmp_path / "m.pgm"), np.where(plan() > 0, 254, 0).astype(np.uint8))
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [12.5, -4.0, 0.0]\n")
    m = load_map(tmp_path / "m.yaml")
    assert m.kind == "ros" and m.origin_xy == (12.5, -4.0) and m.free.sum() == (plan() > 0).sum()
    # the lower-left corner of cell (H-1, 0) is the origin; the top-right corner of (0, W-1) origin + size
    assert m.to_xy((m.shape[0], 0)).tolist() == [12.5, -4.0]
    assert np.allclose(m.to_xy((0, m.shape[1])), [12.5 + 5.0, -4.0 + 3.0])
    assert np.allclose(m.to_rc(m.to_xy((7.25, 3.5))), (7.25, 3.5))


def test_npy_occupancy_values_map_server_thresholds(tmp_path):
    v = np.array([[-1, 0, 19, 20, 65, 66, 100]], np.int8)
    free, occ = cells(v)
    assert free.tolist() == [[False, True, True, False, False, False, False]]
    assert occ.tolist() == [[False, False, False, False, False, True, True]]
    grid = np.zeros((10, 10), np.int8)
    grid[0] = -1
    np.save(tmp_path / "g.npy", grid)
    m = load_map(tmp_path / "g.npy", resolution=0.1, origin=(1.0, 2.0))
    assert m.kind == "occupancy" and m.free.sum() == 90 and m.resolution == 0.1 and m.origin_xy == (1.0, 2.0)
    np.save(tmp_path / "bad.npy", np.array([[0, 7, 101]], np.int16))
    with pytest.raises(ValueError, match=r"value 101 at row 0, col 2; expected -1 \(unknown\) or 0..100"):
        load_map(tmp_path / "bad.npy")


def test_rose2_with_colour_gt(tmp_path):
    img = np.full((40, 60), 205, np.uint8)
    img[2:38, 2:58] = 254
    img[:, 30] = 0
    img[15:25, 30] = 254
    gt = np.zeros((40, 60, 3), np.uint8)
    gt[2:38, 2:30] = (0, 0, 200)
    gt[2:38, 31:58] = (0, 200, 0)
    cv2.imwrite(str(tmp_path / "r.png"), img)
    cv2.imwrite(str(tmp_path / "r_gt.png"), gt)
    m = load_map(f"rose2:{tmp_path / 'r.png'}:gt={tmp_path / 'r_gt.png'}")
    assert m.kind == "rose2" and sorted(np.unique(m.gt)) == [0, 1, 2] and m.free.sum() == (img == 254).sum()


@pytest.mark.parametrize("scale", [2, 1])
def test_resampling_keeps_thin_walls_and_labels_come_back(scale):
    """At 2.5 cm a one-cell wall is half a working cell: the working grid keeps it closed."""
    g = plan(scale)
    m = GridMap(g >= 250, WORKING_CELL_M / scale, source="test")
    w = m.working()
    assert w.shape == (60, 100)
    from scipy import ndimage
    closed = w.free.copy()
    closed[20:38, 49:52] = False                          # shut the door: the rooms must come apart
    assert ndimage.label(closed)[1] == 2
    lab = np.zeros(w.shape, np.int32)
    lab[w.free] = 1
    lab[:, 51:][w.free[:, 51:]] = 2
    back = m.to_input(lab)
    assert back.shape == g.shape and (back[g >= 250] > 0).all()
    assert (back[:, : 45 * scale][g[:, : 45 * scale] >= 250] == 1).all()


def test_coarser_map_upsamples_nearest():
    g = plan()[::2, ::2]                                  # a 10 cm map
    m = GridMap(g >= 250, 0.1, source="test")
    w = m.working()
    assert w.shape == (60, 100) and (w.free[::2, ::2] == m.free).all()
    assert (m.to_input(w.free.astype(np.int32)) == m.free).all()


def test_passages_segments_any_resolution(tmp_path):
    """The project's rule ran at 5 cm only ('resolution_m must be 0.05'); through the working grid a 2.5
    cm map gets the rooms of its 5 cm version."""
    from roomseg_jax import api
    fine = GridMap(plan(2) >= 250, 0.025, source="fine")
    coarse = GridMap(plan(1) >= 250, 0.05, source="coarse")
    a, b = api.segment(fine, "passages"), api.segment(coarse, "passages")
    assert len(a.rooms) == len(b.rooms) == 2
    assert (a.labels[::2, ::2] == b.labels).mean() > 0.98


def test_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.png: no such file"):
        load_map(tmp_path / "nope.png")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: -1\n")
    with pytest.raises(ValueError, match=r"m.yaml: field resolution=-1: expected a number"):
        load_map(tmp_path / "m.yaml")
    (tmp_path / "n.yaml").write_text("image: [\n")
    with pytest.raises(ValueError, match="n.yaml: not valid YAML"):
        load_map(tmp_path / "n.yaml")
    cv2.imwrite(str(tmp_path / "big.png"), plan())
    with pytest.raises(ValueError, match="over the cap of 100"):
        load_map(tmp_path / "big.png", max_cells=100)
    with pytest.raises(ValueError, match="furnished variant applies to ipa image maps only"):
        load_map(tmp_path / "m.yaml", furniture=tmp_path / "big.png")
    with pytest.raises(ValueError, match="no free cell"):
        GridMap(np.zeros((4, 4), bool), source="empty")


def test_import_stays_light():
    """``import roomseg_jax`` (and the loader) import neither jax nor torch."""
    code = ("import sys, roomseg_jax, roomseg_jax.maps; roomseg_jax.__all__; "
            "print(any(m in sys.modules for m in ('jax', 'torch')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_origin_applies_to_formats_without_one(tmp_path):
    cv2.imwrite(str(tmp_path / "m.png"), plan())
    assert load_map(tmp_path / "m.png", origin=(2.0, 3.0)).origin_xy == (2.0, 3.0)
    assert load_map(f"rose2:{tmp_path / 'm.png'}", origin=(2.0, 3.0), resolution=0.1).origin_xy == (2.0, 3.0)
