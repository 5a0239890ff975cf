"""Loaders: ipa PNG maps (+ furnished + GT), ROS map_server YAML + PGM, ROSE2 maps, bad inputs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from roomseg_jax.sim import maps_io
from roomseg_jax.sim.scene import CELL_M, SurfaceKind, passable


def _two_rooms(door_cells: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A 60x100 px map: two rooms split by a wall at cols 48-51 with an opening of ``door_cells``
    rows; returns (map uint8 with free 255 / wall 0, GT image with the opening cut by a line)."""
    img = np.zeros((60, 100), np.uint8)
    img[5:55, 5:95] = 255
    img[5:55, 48:52] = 0
    img[20:20 + door_cells, 48:52] = 255
    gt = img.copy()
    gt[:, 49:51] = 0                      # the GT boundary line through the opening
    return img, gt


def _write(tmp_path, name, img):
    path = tmp_path / name
    assert cv2.imwrite(str(path), img)
    return path


def test_ipa_png_with_furniture_and_gt(tmp_path):
    img, gt = _two_rooms(20)                # a 1.0 m opening between walls: a door frame
    furn = img.copy()
    furn[10:16, 10:30] = 0                  # one table
    scene = maps_io.load_ipa(_write(tmp_path, "m.png", img), _write(tmp_path, "m_furnitures.png", furn),
                             _write(tmp_path, "m_gt.png", gt), seed=1)
    assert scene.shape == img.shape
    assert set(np.unique(scene.room)) == {0, 1, 2}
    free = np.asarray(passable(scene))
    assert ((scene.room > 0) == free).all()
    np.testing.assert_array_equal(scene.top_m[img < 250], scene.ceiling_m)
    table = scene.top_m[10:16, 10:30]
    assert 0.4 <= table.min() == table.max() <= 1.1
    assert scene.surface_kind[scene.surface[12, 12]] == SurfaceKind.FURNITURE
    assert len(scene.doors) == 1
    r0, c0, r1, c1 = scene.doors[0]
    assert abs(abs(r1 - r0) - 20) <= 1.5 and 48 <= c0 <= 52
    lintel = scene.bottom_m[25, 49:51]
    assert (lintel >= 2.0).all() and (lintel <= 2.1).all()
    assert scene.surface_kind[scene.surface[25, 50]] == SurfaceKind.DOOR_FRAME


def test_wide_gt_cut_gets_no_frame(tmp_path):
    img, gt = _two_rooms(34)                # 1.7 m: wider than any door
    scene = maps_io.load_ipa(_write(tmp_path, "m.png", img), gt_path=_write(tmp_path, "g.png", gt))
    assert len(scene.doors) == 0
    assert (scene.top_m[20:54, 48:52] == 0).all()


def test_same_seed_same_scene(tmp_path):
    img, gt = _two_rooms()
    a = maps_io.load_ipa(_write(tmp_path, "m.png", img), gt_path=_write(tmp_path, "g.png", gt), seed=3)
    b = maps_io.load_ipa(tmp_path / "m.png", gt_path=tmp_path / "g.png", seed=3)
    for k in a.keys():
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))


@pytest.mark.parametrize("mode,negate", [("trinary", 0), ("scale", 0), ("trinary", 1), ("raw", 0)])
def test_ros_yaml_pgm(tmp_path, mode, negate):
    img, _ = _two_rooms()
    occ = np.where(img > 0, 254, 0).astype(np.uint8)          # map_server: white free, black occupied
    if negate:
        occ = 255 - occ
    if mode == "raw":
        occ = np.where(img > 0, 0, 100).astype(np.uint8)
    occ[0:3, :] = 205                                          # unknown rows
    _write(tmp_path, "m.pgm", occ)
    (tmp_path / "m.yaml").write_text(
        f"image: m.pgm\nresolution: 0.1\norigin: [-2.0, 1.5, 0.0]\nnegate: {negate}\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n")
    scene = maps_io.load_ros(tmp_path / "m.yaml")
    assert scene.shape == (120, 200)                           # 0.1 m -> resampled to 0.05 m cells
    np.testing.assert_allclose(scene.origin_m, [-2.0, 1.5])
    free = np.asarray(passable(scene))
    np.testing.assert_array_equal(free[::2, ::2], img > 0)
    assert scene.room.max() == 1                               # no GT: one free component


def test_rose2_with_colour_gt(tmp_path):
    img, _ = _two_rooms()
    rose = np.where(img > 0, 254, 0).astype(np.uint8)
    rose[:5] = 205
    colour = np.zeros(img.shape + (3,), np.uint8)
    colour[:, :50] = (40, 200, 10)
    colour[:, 50:] = (200, 20, 90)
    colour[img == 0] = 0
    scene = maps_io.load_rose2(_write(tmp_path, "r.png", rose), _write(tmp_path, "r_gt.png", colour))
    assert set(np.unique(scene.room)) == {0, 1, 2}
    assert scene.room[30, 20] != scene.room[30, 80]


def test_shared_ipa_map(ipa_maps_dir):
    d = ipa_maps_dir
    scene = maps_io.load_ipa(d / "lab_ipa.png", d / "lab_ipa_furnitures.png", d / "lab_ipa_gt_segmentation.png")
    assert scene.shape == (768, 864)
    assert scene.room.max() == 10                              # the README's GT room count
    assert 2 <= len(scene.doors) <= 20
    kinds = np.asarray(scene.surface_kind)[np.asarray(scene.surface)]
    assert (kinds == SurfaceKind.FURNITURE).sum() > 100
    assert ((scene.room > 0) == np.asarray(passable(scene))).all()
    assert (np.asarray(scene.doors) >= 0).all()
    assert scene.top_m.dtype == np.float32 and CELL_M == 0.05


def test_bad_inputs(tmp_path):
    img, gt = _two_rooms()
    good = _write(tmp_path, "m.png", img)
    with pytest.raises(FileNotFoundError, match="not found"):
        maps_io.load_ipa(tmp_path / "missing.png")
    (tmp_path / "text.png").write_text("this is not an image")
    with pytest.raises(ValueError, match="not a readable image"):
        maps_io.load_ipa(tmp_path / "text.png")
    with pytest.raises(ValueError, match="same size"):
        maps_io.load_ipa(good, gt_path=_write(tmp_path, "small.png", gt[:30, :30]))
    (tmp_path / "nores.yaml").write_text("image: m.png\norigin: [0, 0, 0]\n")
    with pytest.raises(ValueError, match="missing required field 'resolution'"):
        maps_io.load_ros(tmp_path / "nores.yaml")
    with pytest.raises(ValueError, match="no free cell"):
        maps_io.load_ipa(_write(tmp_path, "black.png", np.zeros((20, 20), np.uint8)))


# GT room counts of the shared maps (shared/data/README.md); the two largest maps are left out for time
README_ROOMS = {"NLB": 56, "lab_a_scan": 46, "lab_b_scan": 24, "lab_c_scan": 17, "lab_f_scan": 63, "lab_ipa": 10,
                "office_a": 27, "office_b": 30, "office_c": 34, "office_d": 25, "office_f": 27}


def test_every_shared_map_extrudes_with_its_gt_rooms(ipa_maps_dir):
    for name, n_rooms in README_ROOMS.items():
        d = ipa_maps_dir
        scene = maps_io.load_ipa(d / f"{name}.png", d / f"{name}_furnitures.png", d / f"{name}_gt_segmentation.png")
        assert scene.room.max() == n_rooms, name
        assert len(scene.doors) >= n_rooms // 4, f"{name}: only {len(scene.doors)} door frames"
        widths = np.hypot(scene.doors[:, 2] - scene.doors[:, 0], scene.doors[:, 3] - scene.doors[:, 1]) * CELL_M
        assert (widths <= maps_io.DOOR_MAX_M + 0.1).all(), name


def test_a_free_pocket_that_furniture_fills_extrudes_without_ground_truth():
    """No ground truth: the rooms are the free map's components. A pocket that furniture fills
    entirely has no passable cell, hence no room id: the ids stay 1..N over the passable cells and
    its floor takes a valid material (this indexed past the floor table before)."""
    import numpy as np
    from roomseg_jax.sim.maps_io import extrude
    free = np.zeros((40, 60), bool)
    free[2:38, 2:30] = True           # a room
    free[2:38, 34:58] = True          # another
    free[10:14, 31:33] = True         # a pocket between them, filled below
    furniture = np.zeros_like(free)
    furniture[10:14, 31:33] = True
    furniture[2:38, 34:58] = True     # the second room is furniture wall to wall
    scene = extrude(free, furniture)
    room = np.asarray(scene.room)
    assert sorted(np.unique(room[room > 0])) == [1]
    kinds = np.asarray(scene.surface_kind)
    assert (np.asarray(scene.floor_surface) < len(kinds)).all()
