"""Where an episode's doors come from after a scan: the paper's pipeline, rays only, an oracle, or none.

Every source answers ``offer(ready, maps, poses, views, scanned) -> {slot: [Door]}`` for the
episodes that just finished a scan (one call for all of them, so the detector and the Eq. 2
projection run once per round), and hears back ``keep(k, indices)``: which of episode ``k``'s
offered doors its topology map kept; a kept door is not offered again, a rejected one may return
from a later scan. Each source owns that per-episode memory. Offered doors are float64 copies
(``types.Door.as_float64``); the source keeps the extraction's own records to compare against.
``warm_up(nb, map_shape, views)`` compiles the source's device calls for ``nb`` agents ahead
(``BatchRunner.precompile``; nothing for the sources without any).

- ``"detector"`` (the paper, Sec. III-A): ray-gap candidates + the torch detector on all views +
  Eq. 2, fused and paired on the wall-only map (``door_evidence``, then ``doors.extract_doors``);
- ``"rays"``: the same with stage 1 only;
- ``"gt"``: an oracle for tests, every boundary between two ground-truth rooms (door openings and
  open-plan cuts alike) once the agent has seen its middle from within ``gt_door_range_cells``;
- ``"none"``: no doors (the frontier baselines WFD / FFD, which look for no rooms).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import ndimage

from roomseg_jax.explore.types import Door
from roomseg_jax.morphology import dilate_square


class NoDoors:
    """``"none"``: nothing is ever offered."""

    def offer(self, ready, maps, poses, views, scanned) -> dict[int, list[Door]]:
        return {e.slot: [] for e in ready}

    def keep(self, k: int, kept: Sequence[int]) -> None:
        pass


class SceneDoors:
    """``"detector"`` / ``"rays"``: doors extracted from the agent's own scan (paper Sec. III-A).

    ``detector``: a ``detector.DoorDetector`` (``"detector"`` mode; loaded from the shipped weights
    when None) or unused (``"rays"``). ``camera`` / ``sensor_range_m``: the world's."""

    def __init__(self, mode: str, camera, sensor_range_m: float, door_params, evidence_params, detector=None):
        if mode not in ("detector", "rays"):
            raise ValueError(f"SceneDoors mode must be 'detector' or 'rays', got {mode!r}")
        if mode == "detector" and detector is None:
            import detector as det_pkg
            detector = det_pkg.load()
        self.detector = detector if mode == "detector" else None
        self.camera, self.sensor_range_m = camera, sensor_range_m
        self.door_params, self.evidence_params = door_params, evidence_params
        self.known: dict[int, list[Door]] = {}     # episode -> extracted doors its topology kept
        self.offered: dict[int, list[Door]] = {}   # episode -> extracted doors offered this scan

    def offer(self, ready, maps, poses, views, scanned) -> dict[int, list[Door]]:
        from roomseg_jax.explore.doors import evidence as door_evidence
        from roomseg_jax.explore.doors import extraction as doors
        out = {}
        for e in ready:
            if not scanned[e.slot]:   # the goal ended without a move: no new views, no new doors
                self.offered[e.spec.k], out[e.slot] = [], []
        looked = [e for e in ready if scanned[e.slot]]
        if not looked:
            return out
        if "rgb" not in views:
            raise ValueError("door sources 'detector' and 'rays' need the scan views: the environment "
                             "adapter must set view_shape and return rgb / depth from step")
        slots = np.array([e.slot for e in looked])
        ev = door_evidence.scan_evidence(self.detector, np.asarray(views["rgb"])[slots],
                                         np.asarray(views["depth"])[slots], np.asarray(views["view_pose"])[slots],
                                         maps["free"][slots], poses[slots, :2].astype(np.float32),
                                         self.camera, self.sensor_range_m, params=self.evidence_params)
        mode = "fused" if self.detector is not None else "rays"
        for e, evi in zip(looked, ev):
            s = e.slot
            found = doors.extract_doors(wall=maps["wall"][s], obstacle=maps["obstacle"][s], free=maps["free"][s],
                                        robot_rc=poses[s, :2], ray_points=evi.ray_points, ray_valid=evi.ray_valid,
                                        vision_score=evi.vision_score, mode=mode,
                                        known=tuple(self.known.get(e.spec.k, ())), params=self.door_params)
            self.offered[e.spec.k] = found
            out[s] = [d.as_float64() for d in found]
        return out

    def keep(self, k: int, kept: Sequence[int]) -> None:
        offered = self.offered.get(k, [])
        self.known.setdefault(k, []).extend(offered[i] for i in kept)

    def warm_up(self, nb: int, map_shape: tuple[int, int], views: int) -> None:
        from roomseg_jax.explore.doors import evidence as door_evidence
        door_evidence.warm_up(nb, map_shape, (self.camera.height, self.camera.width), views, self.camera,
                              self.sensor_range_m, self.evidence_params)


class GroundTruthDoors:
    """``"gt"``: the scene's ground-truth room boundaries (``SceneInfo.doors``, :func:`gt_separators`)."""

    def __init__(self, infos, range_cells: float):
        self.infos, self.range_cells = infos, range_cells
        self.known: dict[int, set] = {}       # episode -> boundary indices its topology kept
        self.pending: dict[int, list] = {}    # episode -> boundary indices offered this scan

    def offer(self, ready, maps, poses, views, scanned) -> dict[int, list[Door]]:
        out = {}
        for e in ready:
            s = e.slot
            found = gt_doors_seen(self.infos[e.spec.scene].doors, maps["free"][s], maps["explored"][s],
                                  poses[s, :2], self.range_cells, self.known.setdefault(e.spec.k, set()))
            self.pending[e.spec.k] = [i for i, _ in found]
            out[s] = [d for _, d in found]
        return out

    def keep(self, k: int, kept: Sequence[int]) -> None:
        pending = self.pending.get(k, [])
        self.known.setdefault(k, set()).update(pending[i] for i in kept)


def make_door_source(config, infos, detector=None):
    """The door source of ``config.runner.door_source`` (``roomseg_jax.config.Config``)."""
    name = config.runner.door_source
    if name == "none":
        return NoDoors()
    if name == "gt":
        return GroundTruthDoors(infos, config.runner.gt_door_range_cells)
    return SceneDoors(name, config.env.camera, config.env.sensor_range_m, config.doors, config.evidence,
                      detector=detector)


# ---------------------------------------------------------------------------------------- the oracle
def gt_separators(room: np.ndarray, min_cells: int = 4) -> np.ndarray:
    """float32[D, 4] (r0, c0, r1, c1): every stretch of boundary between two ground-truth rooms.

    Door openings and open-plan cuts alike (a scene's door list misses the latter, which its ground
    truth still splits). Each 8-connected run of cells of room a that touch room b (4-neighbours)
    gives one segment along its principal axis, extended by a cell each way so that the virtual
    wall meets the walls.
    """
    room = np.asarray(room)
    out = []
    pairs: dict = {}
    for axis in (0, 1):
        a = room if axis == 0 else room.T
        u, v = a[:-1], a[1:]
        touch = (u > 0) & (v > 0) & (u != v)
        for i, j in np.argwhere(touch):
            key = (min(u[i, j], v[i, j]), max(u[i, j], v[i, j]))
            # the boundary point between the two cell centres, back in (row, col)
            p = (i + 1.0, j + 0.5) if axis == 0 else (j + 0.5, i + 1.0)
            pairs.setdefault(key, []).append(p)
    for key in sorted(pairs):
        pts = np.asarray(pairs[key])
        cells = np.floor(pts).astype(int).clip(0, np.array(room.shape) - 1)
        # runs of the boundary: on the cells' bounding box plus the dilation's reach (a whole map per
        # pair of rooms costs seconds on a big building); components and their order are the same
        lo = np.maximum(cells.min(0) - 2, 0)
        local = cells - lo
        mask = np.zeros(tuple(np.minimum(cells.max(0) + 3, room.shape) - lo), bool)
        mask[local[:, 0], local[:, 1]] = True
        lab, n = ndimage.label(dilate_square(mask, 1), np.ones((3, 3), bool))
        comp = lab[local[:, 0], local[:, 1]]
        for k in range(1, n + 1):
            q = pts[comp == k]
            if len(q) < min_cells:
                continue
            mid = q.mean(0)
            _, _, vt = np.linalg.svd(q - mid, full_matrices=False)
            t = (q - mid) @ vt[0]
            e0, e1 = mid + (t.min() - 1.0) * vt[0], mid + (t.max() + 1.0) * vt[0]
            out.append([e0[0], e0[1], e1[0], e1[1]])
    return np.asarray(out, np.float32).reshape(-1, 4)


def gt_doors_seen(doors: np.ndarray, free: np.ndarray, explored: np.ndarray, robot_rc: np.ndarray,
                  range_cells: float, skip: set) -> list[tuple[int, Door]]:
    """Ground-truth doors the agent has seen: middle explored and within range; waypoints on free cells.

    Waypoints as the authors place them: mid +- 0.85 x width along the normal, shrunk by 0.9 until
    the cell is seen free (at most 12 tries); a door without two such cells is not reported yet.
    """
    out = []
    h, w = free.shape
    for i, (r0, c0, r1, c1) in enumerate(doors):
        if i in skip:
            continue
        p, q = np.array([r0, c0], float), np.array([r1, c1], float)
        mid = (p + q) / 2
        mr, mc = int(mid[0]), int(mid[1])
        if not (0 <= mr < h and 0 <= mc < w) or not explored[mr, mc]:
            continue
        if np.linalg.norm(mid - robot_rc) > range_cells:
            continue
        along = (q - p) / max(np.linalg.norm(q - p), 1e-6)
        normal = np.array([-along[1], along[0]])
        off = float(np.clip(0.85 * np.linalg.norm(q - p), 8.0, 16.0))
        wps = []
        for sgn in (1.0, -1.0):
            d, wp = off, None
            for _ in range(12):
                cand = mid + sgn * d * normal
                rr, cc = int(cand[0]), int(cand[1])
                if 0 <= rr < h and 0 <= cc < w and free[rr, cc]:
                    wp = cand
                    break
                d *= 0.9
            wps.append(wp)
        if wps[0] is not None and wps[1] is not None:
            out.append((i, Door(p, q, np.stack(wps), source="gt")))
    return out
