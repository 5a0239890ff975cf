"""Episode and run outputs: the final room labels, rooms.json, topology.json, metrics, summary, CSV.

Final labels (paper Sec. III-B: a room's segment is its MCL): on the episode's final map the free
cells are split by every door of the topology map drawn as a virtual wall; each 8-connected part
goes to the topology node whose seed or entry waypoint lies in it (parts no node claims get 0);
door-wall cells, and with ``fill="rooms"`` the non-wall obstacles and small holes inside a room
(furniture: ground truths drawn on the unfurnished plan count them as room), take the label of the
nearest room cell within ``fill_radius`` cells, and so do obstacle cells within ``grow_cells`` of a
room (wall points spill about a cell into the room). Ids are 1..N in node order, 0 = no room.
``episode.finish`` then merges regions under ``runner.min_room_m2`` into a neighbour
(``small_rooms.merge_small_rooms``: their ids no longer occur, their nodes carry ``merged_into`` in
``topology.json``, :func:`topology_json`).

Every file of an episode is written into ``episode_<k>.tmp`` and the folder renamed to
``episode_<k>`` at the end, so a killed run never leaves a half-written episode behind.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from scipy import ndimage

from roomseg_jax.explore.rooms.topology import TopologyMap
from roomseg_jax.explore.types import MapFrame
from roomseg_jax.morphology import box

_EIGHT = np.ones((3, 3), bool)


def final_labels(topo: TopologyMap, free: np.ndarray, wall: np.ndarray, explored: np.ndarray,
                 thickness: int, fill: str = "free", fill_radius: int = 20, grow_cells: int = 1,
                 kinds: Sequence[str] = ("door", "passage")) -> np.ndarray:
    """int32[H, W] room ids 1..N (node order), 0 = no room. ``free``/``wall``/``explored`` bool[H, W].
    ``kinds``: the boundaries that divide rooms (``("door",)``: the paper's rooms; the nodes a
    passage split then share one room, the first node's)."""
    if fill not in ("free", "rooms"):
        raise ValueError(f"fill must be 'free' or 'rooms', got {fill!r}")
    walls = topo.door_walls(free.shape, thickness, kinds)
    parts, _ = ndimage.label(free & ~walls, structure=np.ones((3, 3), bool))
    labels = np.zeros(free.shape, np.int32)
    next_id = 1
    for node in topo.graph.nodes:   # each node's ``label``: this call's room id, none where it claims nothing
        topo.graph.nodes[node].pop("label", None)
    for node in sorted(topo.graph.nodes):
        ids = {int(parts[int(a[0]), int(a[1])]) for a in topo.anchors(node)
               if 0 <= int(a[0]) < free.shape[0] and 0 <= int(a[1]) < free.shape[1]}
        ids.discard(0)
        ids = [i for i in ids if not (labels[parts == i] > 0).any()]  # a part goes to the first claimant
        if not ids:
            continue
        labels[np.isin(parts, ids)] = next_id
        topo.graph.nodes[node]["label"] = next_id
        next_id += 1
    if not labels.any():
        return labels
    # the rest on the rooms' bounding box and a ring wider than any reach below: the same answer as
    # on the whole map (every room cell lies inside, and the ring joins the outside as the map's
    # border would), at a fraction of a big building's cost
    (r0, r1), (c0, c1) = box(labels > 0, max(fill_radius, grow_cells) + 2)
    win = (slice(r0, r1), slice(c0, c1))
    sub, free_b, wall_b, explored_b = labels[win], free[win], wall[win], explored[win]
    target = walls[win] & free_b
    if fill == "rooms":
        target = target | (explored_b & ~wall_b & ~free_b) | _furniture_holes(sub, wall_b)
    dist, (ri, ci) = ndimage.distance_transform_edt(sub == 0, return_indices=True)
    # depth points of a wall face spill into the free cell before it: the obstacle map is about a
    # cell fatter than the wall, so the ring of ``grow_cells`` cells around a room is its own
    take = (target & (dist <= fill_radius)) | (explored_b & ~free_b & (dist <= grow_cells))
    take &= sub == 0
    sub[take] = sub[ri[take], ci[take]]   # a view: writes into labels
    return labels


def _furniture_holes(labels: np.ndarray, wall: np.ndarray) -> np.ndarray:
    """bool[H, W]: the unlabelled cells enclosed by rooms whose 8-connected hole touches no wall cell.

    A hole bounded by furniture alone is a footprint the views never reached (room, in a ground
    truth drawn on the unfurnished plan); one that meets the wall band is a wall block or pillar
    standing free in the rooms (a building's inner ring of walls), which is no room's."""
    holes = ndimage.binary_fill_holes(labels > 0) & (labels == 0)
    parts, n = ndimage.label(holes, structure=_EIGHT)
    if n == 0:
        return holes
    walled = np.zeros(n + 1, bool)
    walled[parts[ndimage.binary_dilation(wall, structure=_EIGHT) & holes]] = True
    return holes & ~walled[parts]


def _polygon(mask: np.ndarray, frame: MapFrame) -> list:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return []
    c = max(contours, key=cv2.contourArea)
    c = cv2.approxPolyDP(c, 1.0, True)[:, 0, :]  # (x=col, y=row) pixel corners
    return [frame.to_xy((float(y), float(x))) for x, y in c]


def rooms_json(labels: np.ndarray, topo: TopologyMap, frame: MapFrame) -> dict:
    """Per room: id, area m2, centroid, bbox, polygon (map coordinates), neighbours; per door or
    passage (``kind``): ends, waypoints, width, rooms."""
    res = frame.resolution
    doors = []
    neighbours: dict[int, set] = {}
    for k, d in sorted(topo.doors.items()):
        ids = []
        for w in d.waypoints:
            r, c = int(w[0]), int(w[1])
            ok = 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1]
            ids.append(int(labels[r, c]) if ok else 0)
        if ids[0] and ids[1] and ids[0] != ids[1]:
            neighbours.setdefault(ids[0], set()).add(ids[1])
            neighbours.setdefault(ids[1], set()).add(ids[0])
        doors.append(dict(id=int(k), kind=d.kind, ends=[frame.to_xy(e) for e in d.ends],
                          waypoints=[frame.to_xy(w) for w in d.waypoints],
                          width_m=round(d.width_cells * res, 3), rooms=ids))
    rooms = []
    for i in range(1, int(labels.max(initial=0)) + 1):
        m = labels == i
        if not m.any():
            continue
        rr, cc = np.nonzero(m)
        lo, hi = frame.to_xy((rr.max() + 1, cc.min())), frame.to_xy((rr.min(), cc.max() + 1))
        rooms.append(dict(id=i, area_m2=round(float(m.sum()) * res * res, 3),
                          centroid=frame.to_xy((rr.mean() + 0.5, cc.mean() + 0.5)),
                          bbox=[lo[0], lo[1], hi[0], hi[1]], polygon=_polygon(m, frame),
                          neighbours=sorted(neighbours.get(i, ()))))
    return dict(resolution=res, origin=list(frame.origin_xy), rooms=rooms, doors=doors)


def topology_json(topo: TopologyMap, frame: MapFrame) -> dict:
    """``topology.json`` (node-link, map coordinates): ``TopologyMap.to_json``, and on each node whose
    label region was merged away for its size (``small_rooms.mark_merged``) ``merged_into``: the room
    id of ``labels.npy`` / ``rooms.json`` that holds its cells now (0: dropped, no room)."""
    data = topo.to_json(frame.to_xy)
    for node in data["nodes"]:
        into = topo.graph.nodes[node["id"]].get("merged_into")
        if into is not None:
            node["merged_into"] = int(into)
    return data


def write_label_files(folder: Path, labels: np.ndarray, frame: MapFrame) -> None:
    """``labels.npy`` (int32), ``labels.png`` (16-bit ids) and a map_server ``labels.yaml`` beside them."""
    np.save(folder / "labels.npy", labels.astype(np.int32))
    cv2.imwrite(str(folder / "labels.png"), labels.astype(np.uint16))
    (folder / "labels.yaml").write_text(
        f"image: labels.png\nresolution: {frame.resolution}\n"
        f"origin: [{frame.origin_xy[0]}, {frame.origin_xy[1]}, 0.0]\n"
        "mode: raw\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")


def episode_dir(out: Path, k: int) -> Path:
    return Path(out) / f"episode_{k}"


def episode_done(out: Path, k: int) -> bool:
    return (episode_dir(out, k) / "metrics.json").is_file()


def write_episode(out: Path, k: int, files: dict, labels: np.ndarray, frame: MapFrame,
                  extra_arrays: dict | None = None, map_free: np.ndarray | None = None) -> Path:
    """Writes one episode atomically: ``files`` {name: obj} (a ``.png`` name: a BGR image; an object with
    a ``write(path)`` method, e.g. ``replay.Replay``: writes itself, and a failure leaves
    ``<name>.error.txt`` instead of losing the episode; else JSON), labels, ``extra_arrays`` {name: array}.

    ``map_free`` bool[H, W] (the labels' frame): the free space of the map the exploration built, saved
    as ``map_free.npy`` so that the offline segmenters can run on it (experiments/table1_segmentation.py).
    """
    if map_free is not None and np.shape(map_free) != np.shape(labels):
        raise ValueError(f"map_free is {np.shape(map_free)} but the labels are {np.shape(labels)}: "
                         "they must be in the same frame")
    final = episode_dir(out, k)
    tmp = final.with_name(final.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    write_label_files(tmp, labels, frame)
    if map_free is not None:
        np.save(tmp / "map_free.npy", np.asarray(map_free, bool))
    for name, arr in (extra_arrays or {}).items():
        np.save(tmp / name, arr)
    for name, obj in files.items():
        if callable(getattr(obj, "write", None)):
            try:
                obj.write(tmp / name)
            except Exception as e:  # a picture or video must never lose an episode's results
                (tmp / f"{name}.error.txt").write_text(repr(e) + "\n")
        elif name.endswith(".png"):
            cv2.imwrite(str(tmp / name), obj)
        else:
            (tmp / name).write_text(json.dumps(obj, indent=1, default=_json_default))
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return final


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


NUMERIC = ("precision", "recall", "precision_area", "recall_area", "door_only_precision", "door_only_recall",
           "coverage_ratio", "coverage_m2", "steps", "wall_s", "n_rooms_found")
PERCENT = ("precision", "recall", "precision_area", "recall_area", "door_only_precision", "door_only_recall",
           "coverage_ratio")


def summarize(out: Path, n_episodes: int) -> dict:
    """Reads every ``episode_<k>/metrics.json`` and writes ``summary.json`` and ``episodes.csv``."""
    rows = []
    for k in range(n_episodes):
        p = episode_dir(out, k) / "metrics.json"
        if p.is_file():
            rows.append(json.loads(p.read_text()))
    stats = {}
    for key in NUMERIC:
        vals = [r[key] for r in rows if r.get(key) is not None]
        if vals:
            stats[key] = dict(mean=float(np.mean(vals)), std=float(np.std(vals)), n=len(vals))
    reasons: dict[str, int] = {}
    for r in rows:
        reasons[r["termination"]] = reasons.get(r["termination"], 0) + 1
    summary = dict(episodes=len(rows), expected=n_episodes, stats=stats, termination=reasons)
    (Path(out) / "summary.json").write_text(json.dumps(summary, indent=1))
    cols = ["episode", "scene", "start"] + list(NUMERIC) + ["termination"]
    with open(Path(out) / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return summary


def format_table(summary: dict) -> str:
    """A printed mean +- std table of a run summary."""
    lines = [f"episodes: {summary['episodes']} / {summary['expected']}   termination: {summary['termination']}",
             "| metric | mean | std |", "|---|---:|---:|"]
    for key, s in summary["stats"].items():
        scale = 100.0 if key in PERCENT else 1.0
        unit = " %" if scale == 100.0 else ""
        lines.append(f"| {key}{unit} | {s['mean'] * scale:.2f} | {s['std'] * scale:.2f} |")
    return "\n".join(lines)


def split_totals(splits: list[dict]) -> dict:
    """The batches' time splits (``BatchRunner.time_split``) summed: ``timers`` (seconds per stage),
    ``counts`` (agent steps, slot steps, scans, ...) and ``wall_s``."""
    timers: dict[str, float] = {}
    counts: dict[str, int] = {}
    for s in splits:
        for k, v in s["timers"].items():
            timers[k] = timers.get(k, 0.0) + v
        for k, v in s["counts"].items():
            counts[k] = counts.get(k, 0) + v
    return dict(timers=timers, counts=counts, wall_s=sum(s.get("wall_s", 0.0) for s in splits))


def stage_line(splits: list[dict]) -> str:
    """``time: rollout X s, wavefront X s, ...; N agent-steps/s`` over the batches' time splits (the
    stages overlap nothing; compile time falls inside them)."""
    if not splits:
        return "time: no batch ran (every episode was already written)"
    t = split_totals(splits)
    steps, wall = t["counts"].get("agent_steps", 0), t["wall_s"]
    rate = f"; {steps / wall:.0f} agent-steps/s" if wall > 0 else ""
    return "time: " + ", ".join(f"{k} {v:.1f} s" for k, v in t["timers"].items()) + rate


def run_config_record(config: dict) -> dict:
    """The resolved configuration with package versions and the git revision."""
    import importlib.metadata as md
    versions = {}
    for pkg in ("jax", "jaxlib", "numpy", "scipy", "scikit-learn", "networkx", "torch", "opencv-python-headless"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        rev = None
    return dict(config=config, versions=versions, python=sys.version.split()[0], git_revision=rev)


def anchor_label(labels: np.ndarray, rc) -> int:
    """Label under a (row, col) point, 0 outside (used by viz and tests)."""
    r, c = int(rc[0]), int(rc[1])
    return int(labels[r, c]) if 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1] else 0


__all__ = ["MapFrame", "final_labels", "rooms_json", "topology_json", "write_episode", "episode_done", "summarize",
           "format_table", "run_config_record", "anchor_label"]
