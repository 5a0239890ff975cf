"""sim.robot_map: the robot-built map model (issue 41): determinism, identity at level 0, every
defect present at level >= 1, the ground truth turned with the map, bad arguments refused."""

import cv2
import numpy as np
import pytest
from scipy import ndimage

from roomseg_jax.sim import robot_map as rm
from roomseg_jax.sim.maps_io import scene_from_spec
from roomseg_jax.sim.spec import MAX_ROBOT_LEVEL, parse_map_modifiers
from tests.helpers import rooms

EIGHT = np.ones((3, 3), bool)
# two 10 m x 10 m rooms, a thin wall with a 1 m door between them, furniture in both
FREE = rooms((20, 220, 20, 220), (20, 220, 223, 423), (110, 130, 220, 223), shape=(240, 443))
GT = np.where(FREE, np.where(np.arange(443)[None, :] < 222, 1, 2), 0).astype(np.int32)
FURNITURE = np.zeros_like(FREE)
for r, c in ((60, 60), (150, 120), (80, 300), (170, 380)):
    FURNITURE[r:r + 16, c:c + 24] = True


def _degrade(level, seed=5):
    return rm.degrade(FREE, level, seed, furniture=FURNITURE, gt=GT)


def _clean(out):
    """The map's free cells turned as the model turned them (no other defect)."""
    return rm._rotate(FREE, out.angle_deg) > 0


def test_same_seed_same_map_bit_for_bit():
    a, b = _degrade(2), _degrade(2)
    for x, y in ((a.plain, b.plain), (a.furnished, b.furnished), (a.gt, b.gt)):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    assert a.angle_deg == b.angle_deg
    assert not np.array_equal(_degrade(2, seed=6).plain, a.plain) or _degrade(2, seed=6).plain.shape != a.plain.shape


def test_level_zero_is_the_identity():
    out = _degrade(0)
    assert out.angle_deg == 0.0
    assert np.array_equal(out.plain >= 250, FREE)
    assert np.array_equal(out.furnished >= 250, FREE & ~FURNITURE)
    assert np.array_equal(out.gt, GT)
    assert set(np.unique(out.plain)) <= {rm.FREE, rm.OCCUPIED}


@pytest.mark.parametrize("level", [1, 2, 3])
def test_every_defect_is_present(level):
    out = _degrade(level)
    clean = _clean(out)
    assert out.plain.shape == clean.shape and out.plain.shape[0] >= FREE.shape[0]
    assert 0 < abs(out.angle_deg) <= rm.LEVELS[level].max_angle_deg
    assert set(np.unique(out.plain)) <= {rm.FREE, rm.UNKNOWN, rm.OCCUPIED}
    band = ndimage.binary_dilation(clean, EIGHT, iterations=rm.WALL_BAND) & ~clean
    interior = ndimage.binary_erosion(clean, EIGHT, iterations=6)
    plain = out.plain
    assert (plain[~clean & ~band] == rm.UNKNOWN).mean() > 0.95, "beyond the wall band is unknown"
    edge = clean & ndimage.binary_dilation(~clean, EIGHT)
    assert (plain[edge] == rm.OCCUPIED).any(), "ragged edges: wall bumps into the free space"
    doubled = clean & ~ndimage.binary_erosion(clean, EIGHT, iterations=4) & ~edge
    assert (plain[doubled] == rm.OCCUPIED).sum() > 10, "doubled edges: a wall line 2-3 cells into the room"
    assert (plain[band] == rm.FREE).any(), "gaps and holes: free cells in the wall band"
    assert (plain[band] == rm.UNKNOWN).any(), "unseen wall stretches"
    assert (plain[interior] == rm.OCCUPIED).any(), "speckle: false obstacles in free space"
    assert (plain[interior] == rm.UNKNOWN).any(), "unknown patches inside rooms"
    furniture = rm._rotate(FURNITURE, out.angle_deg) > 0
    assert np.array_equal(out.furnished == rm.OCCUPIED, (plain == rm.OCCUPIED) | (furniture & clean))
    beside = ndimage.binary_dilation(furniture, EIGHT, iterations=2) & ~furniture
    assert ((out.furnished == rm.UNKNOWN) & (plain == rm.FREE) & beside).any(), "scan shadows behind furniture"


def test_laser_fans_through_outer_glass():
    out = rm.degrade(FREE, 3, 1)
    clean = _clean(out)
    beyond = ~ndimage.binary_dilation(clean, EIGHT, iterations=rm.WALL_BAND + 2)
    assert (out.plain[beyond] == rm.FREE).sum() > 20


@pytest.mark.parametrize("level", [1, 3])
def test_ground_truth_turns_with_the_map(level):
    out = _degrade(level)
    clean = _clean(out)
    assert out.gt.shape == out.plain.shape
    assert np.array_equal(out.gt > 0, clean)       # GT is nonzero exactly on the (turned) free cells
    assert set(np.unique(out.gt)) == {0, 1, 2}
    # the room left of the wall stays left: the mean column of room 1 below that of room 2
    cols = np.arange(out.gt.shape[1])[None, :].repeat(out.gt.shape[0], 0)
    assert cols[out.gt == 1].mean() < cols[out.gt == 2].mean()


@pytest.mark.parametrize("kwargs, message", [
    (dict(level=4), "level must be an integer in 0..3"),
    (dict(level=-1), "level must be an integer in 0..3"),
    (dict(level=1.5), "level must be an integer in 0..3"),
    (dict(level=True), "level must be an integer in 0..3"),
    (dict(level=1, seed=-2), "seed must be a non-negative integer"),
    (dict(level=1, gt=np.zeros((5, 5), np.int32)), "robot map gt: expected shape (240, 443)"),
    (dict(level=1, furniture=np.zeros((5, 5), bool)), "robot map furniture: expected shape"),
])
def test_bad_arguments_refused(kwargs, message):
    args = {"seed": 0, **kwargs}
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        rm.degrade(FREE, args.pop("level"), args.pop("seed"), **args)


def test_no_free_cell_refused():
    with pytest.raises(ValueError, match="no free cell"):
        rm.degrade(np.zeros((10, 10), bool), 1)


def test_spec_modifiers():
    assert MAX_ROBOT_LEVEL == rm.MAX_LEVEL
    assert parse_map_modifiers("a/M.png") == {"path": "a/M.png", "robot": 0, "seed": 0, "frames": "gt"}
    assert parse_map_modifiers("M.png:robot=2:seed=7:frames=geometry") == \
        {"path": "M.png", "robot": 2, "seed": 7, "frames": "geometry"}
    for bad, message in (("M.png:robot=4", "robot='4'"), ("M.png:robot=x", "expected an integer"),
                         ("M.png:seed=1:seed=2", "given twice"), ("M.png:frames=doors", "frames='doors'"),
                         ("M.png:noise=1", "unknown field")):
        with pytest.raises(ValueError, match=message):
            parse_map_modifiers(bad)


def test_spec_builds_the_robot_world(tmp_path):
    cv2.imwrite(str(tmp_path / "M.png"), np.where(FREE, 255, 0).astype(np.uint8))
    cv2.imwrite(str(tmp_path / "M_gt_segmentation.png"), np.where(FREE & (GT == 1) | FREE & (GT == 2), 255, 0)
                .astype(np.uint8))
    scene = scene_from_spec(f"{tmp_path / 'M.png'}:robot=2:seed=5")
    want = rm.degrade(FREE, 2, 5).plain
    assert np.asarray(scene.top_m).shape == want.shape
    assert np.array_equal(np.asarray(scene.top_m) <= 0, want >= 250)      # the world's walls are the robot map's
    with pytest.raises(ValueError, match="scene spec .*robot=9"):
        scene_from_spec(f"{tmp_path / 'M.png'}:robot=9")


def test_segment_and_run_take_the_modifier(tmp_path, capsys):
    from roomseg_jax.cli import main as roomseg
    from roomseg_jax.commands import _validate as V
    cv2.imwrite(str(tmp_path / "M.png"), np.where(FREE, 255, 0).astype(np.uint8))
    gt = np.where(FREE, 255, 0).astype(np.uint8)
    gt[110:130, 220:223] = 0
    cv2.imwrite(str(tmp_path / "G.png"), gt)
    spec = f"{tmp_path / 'M.png'}:robot=1:seed=2"
    assert roomseg(["segment", "--method", "distance", "--map", spec, "--gt", str(tmp_path / "G.png"),
                    "--out", str(tmp_path / "seg")]) == 0
    assert np.load(tmp_path / "seg" / "labels.npy").shape == rm.degrade(FREE, 1, 2).plain.shape
    assert roomseg(["segment", "--method", "distance", "--map", spec + ":frames=geometry",
                    "--out", str(tmp_path / "seg2")]) == 2
    assert "frames= chooses the world of roomseg run" in capsys.readouterr().err

    class Args:
        map, furniture, gt, seed = spec, None, str(tmp_path / "G.png"), 0
    m = V.map_input(Args, cap=10 ** 8)
    assert m.gray.shape == m.gt_rooms.shape == rm.degrade(FREE, 1, 2).plain.shape
    assert m.modifiers == {"robot": 1, "seed": 2}
    Args.map = str(tmp_path / "M.png")
    plain = V.map_input(Args, cap=10 ** 8)
    assert plain.modifiers is None and V.run_parts(plain, 1, 0, "ours") != V.run_parts(m, 1, 0, "ours")


def test_render_checks_the_robot_map(tmp_path):
    from roomseg_jax.commands import _validate as V
    cv2.imwrite(str(tmp_path / "M.png"), np.where(FREE, 255, 0).astype(np.uint8))
    m = V.scene_spec("--scene", f"{tmp_path / 'M.png'}:robot=2:frames=geometry", 0, 10 ** 8)
    assert m.shape == rm.degrade(FREE, 2, 0).plain.shape
    with pytest.raises(V.UsageError, match="--scene .*frames='x'"):
        V.scene_spec("--scene", f"{tmp_path / 'M.png'}:frames=x", 0, 10 ** 8)
