"""sim.openings and the ground-truth-free world (issue 41): frames at a map's own wall gaps, never
at the ground truth's boundaries."""

import cv2
import numpy as np
import pytest

from roomseg_jax.sim import openings
from roomseg_jax.sim.maps_io import extrude, scene_from_spec
from roomseg_jax.sim.scene import SurfaceKind
from tests.helpers import rooms


def two_rooms(door_cells=20, wall_cells=3, vertical=True):
    """Two 5 m rooms side by side, a thin wall between them with one gap of ``door_cells``."""
    c = 110 + wall_cells
    free = rooms((10, 110, 10, 110), (10, 110, c, c + 100), (50, 50 + door_cells, 110, c), shape=(120, c + 110))
    return free if vertical else free.T


@pytest.mark.parametrize("vertical", [True, False])
def test_a_frame_lands_in_the_gap(vertical):
    free = two_rooms(vertical=vertical)
    found = openings.find_openings(free)
    assert len(found) == 1
    cells, jambs, (ra, ca, rb, cb) = found[0]
    gap = np.zeros_like(two_rooms())
    gap[50:70, 110:113] = True
    gap = gap if vertical else gap.T
    assert cells.any() and np.array_equal(cells, gap)      # the frame covers the gap's cells, only them
    assert jambs.any() and not (jambs & free).any()
    length = np.hypot(rb - ra, cb - ca)
    assert length == pytest.approx(20, abs=1)


@pytest.mark.parametrize("door_cells", [8, 40])
def test_no_frame_outside_the_door_widths(door_cells):
    assert openings.find_openings(two_rooms(door_cells)) == []


def test_no_frame_across_a_corridor():
    # a 1 m corridor between two thick blocks: its cross-section is 1 m between walls, not a doorway
    free = rooms((10, 30, 10, 200), (30, 50, 95, 115), (50, 70, 10, 200), shape=(80, 210))
    assert openings.find_openings(free) == []


def test_the_geometry_world_never_reads_the_ground_truth():
    free = two_rooms()
    furniture = np.zeros_like(free)
    furniture[20:30, 20:40] = True
    split = np.where(free, np.where(np.arange(free.shape[1]) < 111, 1, 2), 0).astype(np.int32)
    one_room = np.where(free, 7, 0).astype(np.int32)
    scrambled = np.where(free, np.random.default_rng(0).integers(1, 9, free.shape), 0).astype(np.int32)
    worlds = [extrude(free, furniture, gt, seed=3, frames="geometry") for gt in (split, one_room, scrambled)]
    for w in worlds[1:]:
        for field in ("top_m", "bottom_m", "surface", "floor_surface", "surface_kind", "surface_rgb", "doors", "style"):
            assert np.array_equal(np.asarray(getattr(w, field)), np.asarray(getattr(worlds[0], field))), field
    assert len(worlds[0].doors) == 1
    # the ground-truth world does read it: a frame where the GT splits the rooms, none where it does not
    split_cut = split.copy()
    split_cut[50:70, 110:113] = 0
    assert len(extrude(free, None, split_cut, seed=3).doors) == 1
    assert len(extrude(free, None, one_room, seed=3).doors) == 0


def test_frames_and_leaves_are_seeded(monkeypatch):
    free = two_rooms()
    monkeypatch.setattr(openings, "LEAF_SHARE", 1.0)
    found = openings.framed_openings(free, 0)
    a, b = openings.door_leaves(free, found, 4), openings.door_leaves(free, found, 4)
    assert np.array_equal(a, b) and a.any() and not (a & ~free).any()
    rows, cols = np.nonzero(a)
    assert rows.min() >= 48 and rows.max() <= 71            # hinged at a jamb, no farther than the width
    assert np.abs(cols - 111.5).max() <= 21
    world = extrude(free, None, None, seed=4, frames="geometry")
    assert SurfaceKind.DOOR_FRAME in np.asarray(world.surface_kind)


def test_the_world_is_selectable_in_a_spec(tmp_path):
    free = two_rooms()
    cv2.imwrite(str(tmp_path / "M.png"), np.where(free, 255, 0).astype(np.uint8))
    gt = np.where(free, 255, 0).astype(np.uint8)
    gt[50:70, 110:113] = 0                                     # the GT line through the door
    cv2.imwrite(str(tmp_path / "M_gt_segmentation.png"), gt)
    base = str(tmp_path / "M.png")
    assert len(scene_from_spec(base).doors) == 1
    geo = scene_from_spec(base + ":frames=geometry", seed=1)
    assert np.array_equal(np.asarray(geo.doors), np.asarray(extrude(free, None, None, seed=1, frames="geometry").doors))
    with pytest.raises(ValueError, match="frames='doors'"):
        scene_from_spec(base + ":frames=doors")
