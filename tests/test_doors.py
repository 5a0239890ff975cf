"""Door extraction: pairing, filters and waypoints on hand-made maps; Eq. 2 projection of a box."""

from __future__ import annotations

import numpy as np
import pytest

from roomseg_jax.explore.doors import extraction as dx
from roomseg_jax.explore.doors import pairing as px
from roomseg_jax.explore.doors.evidence import EvidenceParams, jamb_mask, scan_evidence
from roomseg_jax.kernels.camera import CameraIntrinsics

H, W = 64, 112
DOOR_COLS = (20, 38)      # opening of the dividing wall: 18 cells = 0.9 m
WIDE_COLS = (60, 96)      # a 36-cell (1.8 m) opening: too wide for a door by default


@pytest.fixture(scope="module")
def house():
    """Two rooms split by a 3-cell wall (rows 30-32) with a door and a wide opening; two tall
    wardrobes (in the wall-only map) stand against the lower room's bottom wall with a
    door-wide gap between them."""
    wall = np.zeros((H, W), bool)
    wall[[0, -1], :] = True
    wall[:, [0, -1]] = True
    wall[30:33, :] = True
    wall[30:33, DOOR_COLS[0]:DOOR_COLS[1]] = False
    wall[30:33, WIDE_COLS[0]:WIDE_COLS[1]] = False
    wall[55:63, 40:52] = True       # wardrobe 1 (against the bottom wall)
    wall[55:63, 68:80] = True       # wardrobe 2: gap cols 52..67 = 16 cells (0.8 m)
    obstacle = wall.copy()
    free = ~obstacle
    return dict(wall=wall, obstacle=obstacle, free=free)


def _extract(house, points, mode="rays", vision=None, robot=(45.0, 30.0), **kw):
    vision = np.zeros((H, W), np.float32) if vision is None else vision
    pts = np.asarray(points, np.float32).reshape(-1, 2)
    return dx.extract_doors(**house, robot_rc=np.array(robot), ray_points=pts,
                            ray_valid=np.ones(len(pts), bool), vision_score=vision, mode=mode, **kw)


def _ends(door):
    return sorted([tuple(np.round(door.p, 1)), tuple(np.round(door.q, 1))], key=lambda e: e[1])


def test_door_found_with_its_jambs_width_and_waypoints(house):
    doors = _extract(house, [[33.5, 19.6]])   # a ray-gap candidate beside the left jamb
    assert len(doors) == 1
    d = doors[0]
    (r0, c0), (r1, c1) = _ends(d)
    assert c0 == pytest.approx(DOOR_COLS[0]) and c1 == pytest.approx(DOOR_COLS[1])
    assert 30 <= r0 <= 33 and 30 <= r1 <= 33
    assert d.width_m == pytest.approx(0.9, abs=1e-5)
    # one waypoint on each side of the wall, on free cells, straight path through the opening
    rows = sorted(d.waypoints[:, 0])
    assert rows[0] < 30 and rows[1] > 33
    for r, c in d.waypoints:
        assert house["free"][int(r), int(c)]


def test_both_jambs_give_one_door(house):
    doors = _extract(house, [[33.5, 19.6], [29.0, 38.5]])
    assert len(doors) == 1


def test_a_snap_behind_the_jamb_still_pairs_with_exact_edges(house):
    """The nearest wall cell may lie a few cells back from the jamb's end (a blob centroid beside
    the jamb): the segment then runs through wall first; the opening is its one clear run."""
    doors = _extract(house, [[29.0, 16.5]])        # snaps to wall cell (30, 16), 4 cells behind
    assert len(doors) == 1
    (_, c0), (_, c1) = _ends(doors[0])
    assert c0 == pytest.approx(DOOR_COLS[0], abs=1e-3) and c1 == pytest.approx(DOOR_COLS[1], abs=1e-3)
    assert doors[0].width_m == pytest.approx(0.9, abs=1e-4)
    assert _extract(house, [[29.0, 16.5]], params=dx.DoorParams(jamb_run_cells=2)) == []


def _corner_house():
    """A 3-cell wall (rows 30-32) from the building's 3-cell side wall (cols 0-2) to the right,
    with an 18-cell door right beside the side wall (cols 3-20): one jamb is the crossing wall."""
    wall = np.zeros((H, W), bool)
    wall[[0, -1], :] = True
    wall[:, [0, -1]] = True
    wall[:, 0:3] = True
    wall[30:33, 21:] = True
    return dict(wall=wall, obstacle=wall.copy(), free=~wall)


def test_a_door_beside_a_crossing_wall_is_found():
    corner = _corner_house()
    doors = _extract(corner, [[33.5, 21.6]], robot=(45.0, 12.0))
    assert len(doors) == 1
    (_, c0), (_, c1) = _ends(doors[0])
    assert c0 == pytest.approx(3.0, abs=1e-3) and c1 == pytest.approx(21.0, abs=1e-3)
    assert _extract(corner, [[33.5, 21.6]], robot=(45.0, 12.0),
                    params=dx.DoorParams(corner_jambs=False)) == []


def test_a_cut_across_a_corridor_from_a_t_junction_is_no_door():
    """A 1.1 m corridor (rows 23-44) whose upper wall meets a room wall (T junction, cols 50-52):
    from the T across to the lower wall looks like a door beside a crossing wall, but its upper
    end is no wall's end (the corridor wall runs on across it)."""
    wall = np.zeros((H, W), bool)
    wall[[0, -1], :] = True
    wall[:, [0, -1]] = True
    wall[20:23, :] = True
    wall[45:48, :] = True
    wall[0:23, 50:53] = True
    corridor = dict(wall=wall, obstacle=wall.copy(), free=~wall)
    assert _extract(corridor, [[23.5, 51.5]], robot=(34.0, 30.0)) == []


def test_width_range_is_configurable(house):
    wide = [[33.5, 59.5]]
    assert _extract(house, wide) == []
    params = dx.DoorParams(max_door_width_m=2.0)
    doors = _extract(house, wide, params=params)
    assert len(doors) == 1 and doors[0].width_m == pytest.approx(1.8, abs=1e-5)
    with pytest.raises(ValueError, match="min_door_width_m"):
        dx.DoorParams(min_door_width_m=1.0, max_door_width_m=0.8)


def test_corner_and_open_floor_are_no_doors(house):
    assert _extract(house, [[1.5, 1.5]]) == []        # a room corner
    assert _extract(house, [[15.0, 60.0]]) == []      # the middle of a room


def test_vision_removes_the_furniture_gap_that_rays_report(house):
    """The paper's point in miniature: the gap between two wardrobes looks like a door to the rays."""
    cands = [[33.5, 19.6], [54.0, 51.6]]                     # true jamb, wardrobe edge
    rays = _extract(house, cands, robot=(45.0, 60.0))
    assert len(rays) == 2                                    # the true door and the wardrobe gap
    vision = np.zeros((H, W), np.float32)
    vision[29:34, 18:21] = 0.9                               # the detector saw only the true door
    for mode in ("fused", "vision"):
        doors = _extract(house, cands, mode=mode, vision=vision, robot=(45.0, 60.0))
        assert len(doors) == 1, mode
        assert _ends(doors[0])[0][1] == pytest.approx(DOOR_COLS[0])
        assert doors[0].score == pytest.approx(0.9)


def test_known_doors_are_not_reported_again(house):
    first = _extract(house, [[33.5, 19.6]])
    assert _extract(house, [[29.0, 38.5]], known=tuple(first)) == []


def test_bad_inputs(house):
    with pytest.raises(ValueError, match="mode"):
        _extract(house, [[33.5, 19.6]], mode="both")
    with pytest.raises(ValueError, match="shape"):
        dx.extract_doors(wall=house["wall"], obstacle=house["obstacle"][:10], free=house["free"],
                         robot_rc=np.zeros(2), ray_points=np.zeros((0, 2)), ray_valid=np.zeros(0, bool),
                         vision_score=np.zeros((H, W), np.float32))


class _FakeDetector:
    """Returns one open-door box in view 0 of agent 1 (flattened index V + 0)."""

    def __init__(self, box, n_views):
        from detector.boxes import Detections
        empty = Detections(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64))
        hit = Detections(np.asarray([box], np.float32), np.array([0.8], np.float32), np.array([0]))
        self.out = [empty] * n_views + [hit] + [empty] * (n_views - 1)

    def detect(self, images, min_score=None):
        assert len(images) == len(self.out)
        return self.out


def test_box_projects_onto_the_right_map_cells():
    """A wall 2 m in front of the camera; the box's jamb strips land on the wall's cells (Eq. 2)."""
    cam = CameraIntrinsics()
    B, V, Hm, Wm = 2, 2, 80, 80
    depth = np.full((B, V, cam.height, cam.width), 2.0, np.float32)
    rgb = np.zeros((B, V, cam.height, cam.width, 3), np.uint8)
    robot = np.array([[40.0, 10.0], [40.0, 10.0]], np.float32)
    poses = np.zeros((B, V, 3), np.float32)
    poses[..., :2] = robot[:, None]
    poses[:, 1, 2] = np.pi / 2                      # view 1 looks along +row (unused)
    box = (54.0, 30.0, 74.0, 120.0)                 # x0, y0, x1, y1 pixels
    free = np.ones((B, Hm, Wm), bool)
    ev = scan_evidence(_FakeDetector(box, V), rgb, depth, poses, free, robot, cam, 3.0)
    assert len(ev) == B and not ev[0].vision_score.any()       # agent 0 had no box
    hit = np.argwhere(ev[1].vision_score > 0)
    assert np.allclose(ev[1].vision_score[ev[1].vision_score > 0], 0.8)
    # heading 0: forward = +col, right = +row; a point at planar depth z, tangent x lies at
    # col = 10 + z / cell, row = 40 + x z / cell
    assert set(hit[:, 1]) == {10 + 40}
    mask = jamb_mask(np.asarray(box), depth[1, 0], EvidenceParams())
    cols = np.flatnonzero(mask.any(0))
    x = cam.column_tangents()[cols]
    expected_rows = set(np.floor(40 + x * 2.0 / 0.05).astype(int))
    assert set(hit[:, 0]) == expected_rows
    # strips of round(0.15 x 20) = 3 px straddling both box edges
    assert cols.tolist() == [53, 54, 55, 56, 71, 72, 73, 74]


def test_match_doors_needs_both_ends_within_tolerance():
    from roomseg_jax.benchmarks.door_eval import match_doors
    gt = np.array([[30.0, 20.0, 30.0, 38.0], [30.0, 60.0, 30.0, 80.0]], np.float32)

    def door(p, q, score=1.0):
        return dx.Door(np.array(p, np.float32), np.array(q, np.float32), np.zeros((2, 2), np.float32),
                       0.9, score, "rays")
    found = [door([31, 38], [31, 20]),            # reversed ends, 1 cell off: true
             door([30, 20], [30, 45]),            # second end 7 cells off: false
             door([30, 61], [30, 79], 0.5)]       # true
    assert match_doors(found, gt, 6.0) == (2, 1)
    assert match_doors([door([31, 38], [31, 20]), door([30, 21], [30, 37])], gt, 6.0) == (1, 1)  # once


def test_candidates_on_the_scored_box_equal_the_whole_map_ones():
    """vision / fused candidates computed on the box around the scored cells equal scipy on the
    whole map, bit for bit (fresh random blobs, some on the grid's edge, ray points in and out)."""
    from scipy import ndimage

    from roomseg_jax.explore.doors.extraction import DoorParams, fused_candidates, vision_candidates
    rng = np.random.default_rng()
    params = DoorParams()
    for _ in range(5):
        score = np.zeros((90, 130), np.float32)
        for _ in range(rng.integers(1, 6)):
            r, c = rng.integers(0, 90), rng.integers(0, 130)
            score[max(r - 2, 0):r + 3, max(c - 3, 0):c + 2] = rng.uniform(0.1, 1.0)
        score[rng.random(score.shape) < 0.7] = 0.0
        mask = score > 0
        lab, n = ndimage.label(mask, structure=np.ones((3, 3)))
        idx = np.arange(1, n + 1)
        want_c = np.asarray(ndimage.center_of_mass(mask, lab, idx), np.float32).reshape(-1, 2) + 0.5
        want_s = np.asarray(ndimage.maximum(score, lab, idx), np.float32)
        got_c, got_s = vision_candidates(score, params)
        np.testing.assert_array_equal(got_c, want_c)
        np.testing.assert_array_equal(got_s, want_s)
        rays = rng.uniform([-5, -5], [95, 135], (40, 2)).astype(np.float32)
        near = ndimage.maximum_filter(score, size=2 * params.match_radius_cells + 1, mode="constant")
        keep = [(p, near[int(p[0]), int(p[1])]) for p in rays
                if 0 <= p[0] < 90 and 0 <= p[1] < 130 and near[int(p[0]), int(p[1])] > 0]
        pts, sc = fused_candidates(rays, score, params)
        np.testing.assert_array_equal(pts, np.asarray([p for p, _ in keep], np.float32).reshape(-1, 2))
        np.testing.assert_array_equal(sc, np.asarray([s for _, s in keep], np.float32))
    empty = np.zeros((20, 20), np.float32)
    assert vision_candidates(empty, params)[0].shape == (0, 2)
    assert fused_candidates(np.ones((3, 2), np.float32), empty, params)[0].shape == (0, 2)


def test_vision_scores_on_scan_windows_equal_the_whole_map():
    """Eq. 2 projected into each agent's scan window (door_evidence.scan_windows) and pasted equals
    the projection into the whole map, bit for bit; fresh random masks, depths and poses, one
    agent by a corner of the map; a map smaller than the window falls back to the whole map."""
    from roomseg_jax.explore.doors import evidence as de
    cam = CameraIntrinsics()
    rng = np.random.default_rng()
    H, W, B, V, K = 260, 330, 3, 4, 16
    centres = np.array([[130.0, 160.0], [20.0, 15.0], [240.0, 300.0]])
    poses = np.concatenate([np.repeat(centres[:, None], V, 1) + rng.normal(0, 0.3, (B, V, 2)),
                            rng.uniform(-np.pi, np.pi, (B, V, 1))], -1).astype(np.float32)
    masks = rng.random((K, cam.height, cam.width)) < 0.2
    depth = rng.uniform(0.2, 4.0, (B * V, cam.height, cam.width)).astype(np.float32)
    views = rng.integers(0, B * V, K)
    scores = rng.uniform(0.1, 1.0, K).astype(np.float32)
    args = (masks, depth[views], poses.reshape(-1, 3)[views], scores, (views // V).astype(np.int32))
    kw = dict(camera=cam, n_agents=B, sensor_range_m=3.0)
    whole = np.asarray(de._vision_scores(*args, np.zeros((B, 2), np.int32), map_shape=(H, W), **kw))
    origins, size = de.scan_windows(poses, (H, W), cam, 3.0)
    assert size[0] < H and size[1] < W
    win = np.asarray(de._vision_scores(*args, origins, map_shape=size, **kw))
    pasted = np.zeros_like(whole)
    for b, (r0, c0) in enumerate(origins):
        pasted[b, r0:r0 + size[0], c0:c0 + size[1]] = win[b]
    assert (whole > 0).sum() > 100
    np.testing.assert_array_equal(pasted, whole)
    assert de.scan_windows(poses, (150, 400), cam, 3.0)[1] == (150, 400)


def _walls_with_gaps(rng):
    """(wall, obstacle, gaps): a random map of 80-160 cells a side crossed by 3-6 two-cell walls (rows
    or columns, crossing each other) with one 13-23-cell gap each; obstacle = the walls and 0.3 % noise
    cells; gaps: each gap's centre (row, col)."""
    h, w = (int(x) for x in rng.integers(80, 160, 2))
    wall = np.zeros((h, w), bool)
    gaps = []
    for _ in range(int(rng.integers(3, 7))):
        r, c = int(rng.integers(5, h - 5)), int(rng.integers(5, w - 5))
        gap = int(rng.integers(13, 24))
        if rng.random() < 0.5:
            wall[r:r + 2, :] = True
            wall[r:r + 2, c:c + gap] = False
            gaps.append((r + 1.0, c + gap / 2))
        else:
            wall[:, c:c + 2] = True
            wall[r:r + gap, c:c + 2] = False
            gaps.append((r + gap / 2, c + 1.0))
    return wall, wall | (rng.random((h, w)) < 0.003), gaps


def test_pairing_on_the_nearby_wall_cells_equals_pairing_on_all_of_them(monkeypatch):
    """``pair_candidate`` looks only at the wall cells its snap and pairing can reach (a row band of
    ``np.argwhere``'s order) and takes the scan's ``wall | obstacle`` once, and ``extract_doors``
    finds the wall cells on its candidates' box: the same (p, q) and the same doors as over every
    wall cell of the map, on fresh random walls with door-wide gaps, candidates near the gaps and
    anywhere."""
    rng = np.random.default_rng()
    params = dx.DoorParams()
    cases = paired = found_doors = 0
    for _ in range(40):
        wall, obstacle, gaps = _walls_with_gaps(rng)
        h, w = wall.shape
        wall_rc = np.argwhere(wall)
        points = [np.asarray(g) + rng.normal(0, 3, 2) for g in gaps] + list(rng.uniform(0, [h, w], (10, 2)))
        # all the candidates of a scan at once, and each alone (its own small box)
        for pts in [np.asarray(points, np.float32)] + [np.asarray([p], np.float32) for p in points[:len(gaps)]]:
            args = dict(wall=wall, obstacle=obstacle, free=~obstacle, robot_rc=pts[0].astype(np.float64),
                        ray_points=pts, ray_valid=np.ones(len(pts), bool),
                        vision_score=np.zeros((h, w), np.float32), mode="rays")
            got_doors = dx.extract_doors(**args)
            with monkeypatch.context() as m:   # every wall cell of the map
                m.setattr(dx, "wall_cells_near", lambda wall, cands, params: np.argwhere(wall))
                want_doors = dx.extract_doors(**args)
            assert [(d.p.tolist(), d.q.tolist()) for d in got_doors] == \
                [(d.p.tolist(), d.q.tolist()) for d in want_doors]
            found_doors += len(want_doors)
        for pt in points:
            got = px.pair_candidate(pt, wall, wall_rc, obstacle, params, wall | obstacle)
            with monkeypatch.context() as m:
                m.setattr(px, "_within", lambda cells, point, reach: cells)
                want = px.pair_candidate(pt, wall, wall_rc, obstacle, params)
            cases += 1
            assert (got is None) == (want is None)
            if got is not None:
                paired += 1
                np.testing.assert_array_equal(got[0], want[0])
                np.testing.assert_array_equal(got[1], want[1])
    assert paired >= 10 and found_doors >= 2   # the comparisons above saw pairs and doors


def test_pairing_all_candidates_at_once_equals_pairing_each_alone(monkeypatch):
    """``pair_candidates`` tests the openings of all of a scan's candidates together: each result is
    the same, bit for bit, as the candidate's own call, and as without the coarse pass
    (``_may_pair``), on fresh random walls with door-wide gaps and crossing walls (corner jambs), with
    candidates near the gaps, far from any wall, and repeated."""
    rng = np.random.default_rng()
    params = dx.DoorParams()
    paired = 0
    for _ in range(30):
        wall, obstacle, gaps = _walls_with_gaps(rng)
        h, w = wall.shape
        wall_rc = np.argwhere(wall)
        points = np.asarray([np.asarray(g) + rng.normal(0, 3, 2) for g in gaps]
                            + list(rng.uniform(0, [h, w], (10, 2))), np.float32)
        points = np.concatenate([points, points[:2]])   # a candidate twice
        got = px.pair_candidates(points, wall, wall_rc, obstacle, params, wall | obstacle)
        assert len(got) == len(points)
        with monkeypatch.context() as m:   # without the coarse pass: it rules out nothing the full test keeps
            m.setattr(px, "_may_pair", lambda a, b, *args: np.ones(len(a), bool))
            full = px.pair_candidates(points, wall, wall_rc, obstacle, params, wall | obstacle)
        assert [None if g is None else (g[0].tolist(), g[1].tolist()) for g in got] == \
            [None if g is None else (g[0].tolist(), g[1].tolist()) for g in full]
        for pt, g in zip(points, got):
            want = px.pair_candidates(pt[None], wall, wall_rc, obstacle, params)[0]
            assert (g is None) == (want is None)
            if g is not None:
                paired += 1
                np.testing.assert_array_equal(g[0], want[0])
                np.testing.assert_array_equal(g[1], want[1])
    assert paired >= 10
    assert px.pair_candidates(np.zeros((0, 2)), wall, wall_rc, obstacle, params) == []


def test_lookup_equals_a_per_point_reference():
    """``_lookup`` / ``_lookup_all``: the grid's value at each float point's cell (floor), False off
    the grid, on fresh random grids and points in and around them (negative fractions included)."""
    rng = np.random.default_rng()
    for _ in range(5):
        h, w = (int(x) for x in rng.integers(3, 40, 2))
        grids = (rng.random((h, w)) < 0.5, rng.random((h, w)) < 0.3)
        pts = rng.uniform(-3, [h + 3, w + 3], (7, 11, 2))
        want = [np.array([[bool(0 <= np.floor(r) < h and 0 <= np.floor(c) < w and g[int(np.floor(r)), int(np.floor(c))])
                           for r, c in row] for row in pts]) for g in grids]
        for g, got, ref in zip(grids, px._lookup_all(grids, pts), want):
            np.testing.assert_array_equal(got, ref)
            np.testing.assert_array_equal(px._lookup(g, pts), ref)


class _BoxesPerImage:
    """Open-door boxes for chosen flattened view indices (agent * V + view), none elsewhere."""

    def __init__(self, boxes: dict):
        from detector.boxes import Detections
        self.boxes, self.Detections = boxes, Detections

    def detect(self, images, min_score=None):
        out = []
        for i in range(len(images)):
            b = self.boxes.get(i, [])
            out.append(self.Detections(np.asarray(b, np.float32).reshape(-1, 4), np.full(len(b), 0.7, np.float32),
                                       np.zeros(len(b), np.int64)))
        return out


def test_scan_evidence_of_a_batch_equals_each_agent_alone():
    """The device calls see the agents padded to a power of two and the boxes to a bucket times a
    power of two: every agent's evidence (ray candidates, vision scores, detections) equals that of
    a batch of that agent alone, bit for bit (3 agents: one pad agent; 0 to 20 boxes per agent)."""
    rng = np.random.default_rng()
    cam = CameraIntrinsics(width=32, height=32)
    B, V, Hm, Wm = 3, 2, 120, 140
    depth = rng.uniform(0.5, 2.5, (B, V, cam.height, cam.width)).astype(np.float32)
    rgb = np.zeros((B, V, cam.height, cam.width, 3), np.uint8)
    robot = rng.uniform(30, 90, (B, 2)).astype(np.float32)
    poses = np.zeros((B, V, 3), np.float32)
    poses[..., :2] = robot[:, None]
    poses[..., 2] = rng.uniform(-np.pi, np.pi, (B, V))
    free = rng.random((B, Hm, Wm)) < 0.9
    n_boxes = [0, int(rng.integers(1, 4)), 20]   # 20: past the first bucket of 16
    boxes = {}
    for b, n in enumerate(n_boxes):
        for _ in range(n):
            x0, y0 = rng.uniform(0, 20, 2)
            boxes.setdefault(b * V + int(rng.integers(V)), []).append([x0, y0, x0 + rng.uniform(4, 12), y0 + 10])
    together = scan_evidence(_BoxesPerImage(boxes), rgb, depth, poses, free, robot, cam, 3.0)
    assert together[2].vision_score.any() and not together[0].vision_score.any()
    for b in range(B):
        own = {i - b * V: v for i, v in boxes.items() if b * V <= i < (b + 1) * V}
        alone = scan_evidence(_BoxesPerImage(own), rgb[b:b + 1], depth[b:b + 1], poses[b:b + 1], free[b:b + 1],
                              robot[b:b + 1], cam, 3.0)[0]
        np.testing.assert_array_equal(together[b].ray_points, alone.ray_points)
        np.testing.assert_array_equal(together[b].ray_valid, alone.ray_valid)
        np.testing.assert_array_equal(together[b].vision_score, alone.vision_score)
        assert [len(d) for d in together[b].detections] == [len(d) for d in alone.detections]


def test_warm_up_compiles_what_a_scan_of_that_many_agents_runs():
    """``door_evidence.warm_up(nb, ...)`` compiles both device calls of a scan of 3 or 4 agents (padded
    to 4) with up to one bucket of boxes: the scans after it compile nothing."""
    from roomseg_jax.explore.doors import evidence as de
    cam = CameraIntrinsics(width=32, height=32)
    V, Hm, Wm = 2, 96, 104
    de.warm_up(4, (Hm, Wm), (cam.height, cam.width), V, cam, 3.0)
    before = de._vision_scores._cache_size(), de._ray_candidates._cache_size()
    for B in (3, 4):
        depth = np.full((B, V, cam.height, cam.width), 1.5, np.float32)
        poses = np.zeros((B, V, 3), np.float32)
        poses[..., :2] = (48.0, 52.0)
        ev = scan_evidence(_BoxesPerImage({1: [[4.0, 4.0, 14.0, 20.0]]}), np.zeros((B, V, 32, 32, 3), np.uint8), depth,
                           poses, np.ones((B, Hm, Wm), bool), poses[:, 0, :2].copy(), cam, 3.0)
        assert ev[0].vision_score.any()
    assert (de._vision_scores._cache_size(), de._ray_candidates._cache_size()) == before
