"""The Python face of roomseg-jax: load a map, segment it offline or explore it, write and query the
result. ``import roomseg_jax`` exposes these names lazily (no jax until a function runs).

>>> import roomseg_jax as rs
>>> m = rs.load_map("map.yaml")                       # PNG, PGM, YAML, rose2:..., .npy, BAG[:TOPIC[@TIME]]
>>> seg = rs.segment(m, method="passages")            # a Segmentation on the map's own grid
>>> seg.rooms[0].area_m2, seg.graph.number_of_edges()
>>> rs.write(seg, "out/")                             # the files of ``roomseg segment`` / a run's episode
>>> rs.query("out/", point=(2.0, 3.5))                # the room at a map-frame point, its neighbours, doors

``segment`` runs an offline segmenter (``baselines.offline.get_segmenter``) on the map resampled to
the 5 cm working grid, then brings the labels back to the map's grid (``maps.GridMap``). ``explore``
runs episodes of an exploration method through ``methods.run_batches``, the runner ``roomseg run``
uses, and reads each episode's outputs back as a ``Segmentation`` on the map's grid.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from roomseg_jax.export.record import Segmentation
from roomseg_jax.maps import GridMap, load_map as _load_map

__all__ = ["load_map", "segment", "explore", "write", "query"]


def load_map(spec, **kwargs) -> GridMap:
    """A map from any format (``maps.load.load_map``: ``resolution``, ``origin``, ``gt``, ``furniture``,
    ``max_cells``)."""
    return _load_map(spec, **kwargs)


def _as_map(m) -> GridMap:
    return m if isinstance(m, GridMap) else _load_map(m)


def _scores(labels: np.ndarray, gt) -> dict:
    if gt is None:
        return {}
    from roomseg_jax.metrics import segmentation_scores
    return segmentation_scores(labels, gt)


def segment(map, method: str = "passages", **params) -> Segmentation:
    """Offline segmentation of a complete ``map`` (a ``GridMap`` or a spec for :func:`load_map`) with
    ``method`` (morphological | distance | voronoi | passages); ``params``: the segmenter's keywords.
    ``metrics``: the method, ``n_rooms_found`` (as a run's) and, where the map has a ground truth, the scores
    (``metrics.segmentation_scores`` on the map's grid)."""
    from roomseg_jax.baselines.offline import get_segmenter
    from roomseg_jax.export.describe import describe
    from roomseg_jax.maps.grid import WORKING_CELL_M
    m = _as_map(map)
    work = m.working()
    labels = m.to_input(get_segmenter(method)(work.free, WORKING_CELL_M, **params))
    rooms, bounds = describe(labels, m.free, m.resolution)
    metrics = dict(method=method, map=m.source, params=params, n_rooms_found=len(rooms), **_scores(labels, m.gt))
    return Segmentation(labels, m, tuple(rooms), tuple(bounds), method, metrics)


def _config(config):
    from roomseg_jax.config import Config
    if config is None:
        return Config()
    return config if isinstance(config, Config) else Config().replace(dict(config))


def _starts(info, starts, seed: int, config) -> np.ndarray:
    """float32[K, 3] (row, col, heading) working cells: ``starts`` seeded random starts (an int), or
    (x, y[, theta]) map metres / radians each, checked as ``roomseg run`` checks them."""
    from roomseg_jax.sim.scene import CELL_M
    from roomseg_jax.sim.starts import check_start_reach, sample_starts
    radius = config.env.robot_radius_m / CELL_M
    if isinstance(starts, (int, np.integer)):
        out = sample_starts(info.passable, int(starts), seed, radius_cells=radius)
    else:
        f = info.frame
        rows = []
        for s in starts:
            x, y, *th = (float(v) for v in s)
            rows.append([f.height - (y - f.origin_xy[1]) / f.resolution, (x - f.origin_xy[0]) / f.resolution,
                         -th[0] if th else 0.0])    # map heading (ccw from +x) -> grid heading (cw from +col)
        out = np.asarray(rows, np.float32)
    check_start_reach(info.passable, out, radius, to_xy=info.frame.to_xy)
    return out


def _episode(folder: Path, m: GridMap, method: str) -> Segmentation:
    """An episode folder (``explore.run.episode.finish``) as a ``Segmentation`` on ``m``'s grid."""
    import json

    from roomseg_jax.export.describe import boundaries_from, neighbours_of, rooms_of
    labels = m.to_input(np.load(folder / "labels.npy"))
    rooms_json = json.loads((folder / "rooms.json").read_text()) if (folder / "rooms.json").is_file() else {}
    doors = {d["id"]: SimpleNamespace(ends=m.to_rc(d["ends"]), waypoints=m.to_rc(d["waypoints"]), kind=d["kind"])
             for d in rooms_json.get("doors", [])}
    bounds = boundaries_from(doors, labels, m.resolution)
    rooms = rooms_of(labels, m.resolution, neighbours_of(bounds))
    read = {n: json.loads((folder / n).read_text()) for n in ("metrics.json", "topology.json", "trajectory.json",
                                                             "coverage.json") if (folder / n).is_file()}
    extra = {n: read[n] for n in ("trajectory.json", "coverage.json") if n in read}
    return Segmentation(labels, m, tuple(rooms), tuple(bounds), method, read.get("metrics.json", {}),
                        read.get("topology.json"), extra)


def explore(map, starts=1, config=None, *, seed: int = 0, method: str = "ours", out=None,
            batch: int = 16) -> list[Segmentation]:
    """Explores ``map`` (a ``GridMap`` or a spec) from ``starts`` (a count of seeded random starts, or a
    list of (x, y[, theta]) map-frame starts) with ``method`` (ours | wfd | ffd | learned) and
    ``config`` (an ``roomseg_jax.config.Config``, a {dotted key: value} dict, or None: the defaults, doors
    from the detector). One ``Segmentation`` per episode, on the map's grid; ``out``: the run folder
    (``episode_<k>/`` as ``roomseg run`` writes them; None: a temporary folder, removed)."""
    from roomseg_jax.explore.run.scenes import scene_info
    from roomseg_jax.explore.types import EpisodeSpec
    from roomseg_jax.methods import run_batches
    from roomseg_jax.sim.env import check_starts
    m, cfg = _as_map(map), _config(config)
    if method != "ours":
        cfg = cfg.replace({"runner.door_source": "none"})
    scene = m.scene(seed)
    gt = None
    if m.gt is not None:   # as roomseg run: the ipa ground truth as given, the others' as extruded
        gt = m.working().gt if m.kind == "ipa" else np.where(np.asarray(scene.room) > 0, scene.room, 0).astype(np.int32)
    info = scene_info(scene, gt, m.source, m.fill)
    starts = _starts(info, starts, seed, cfg)
    check_starts(scene, starts, cfg.env.robot_radius_m)     # in a wall or off the map: refused, as by run
    specs = [EpisodeSpec(k=k, scene=0, start=s) for k, s in enumerate(starts)]
    with tempfile.TemporaryDirectory(prefix="roomseg-explore-") as tmp:
        folder = Path(out) if out is not None else Path(tmp)
        run_batches([scene], [info], specs, cfg, folder, batch, seed, method=method)
        return [_episode(folder / f"episode_{s.k}", m, method) for s in specs]


def write(result: Segmentation, out, overlay: bool = True) -> dict:
    """Writes ``result``'s files into folder ``out`` (``export.writer.write_result``); {name: path}."""
    return result.write(out, overlay=overlay)


def query(out, point=None, room=None) -> dict:
    """The room at map-frame ``point`` (x, y) metres, or room ``room``, of a written result folder:
    the room, its neighbours and the doors between them (``export.query.query``)."""
    from roomseg_jax.export.query import query as _query
    return _query(out, point=point, room=room)
