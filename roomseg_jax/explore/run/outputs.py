"""Episode and run outputs: rooms.json, topology.json, metrics, summary, CSV.

The labels themselves come from ``rooms.final`` (``final_rooms``); nodes merged there as too small
carry ``merged_into`` in ``topology.json`` (:func:`topology_json`).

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

import cv2
import numpy as np

from roomseg_jax.explore.rooms.topology import TopologyMap
from roomseg_jax.explore.types import MapFrame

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


EVENTS = "events.jsonl"   # the episode's event log, written live into its temp folder (bookkeeping.EpisodeEvents)


def events_path(out: Path, k: int) -> Path:
    """Where episode ``k``'s event log is written while it runs: inside its temp folder."""
    final = episode_dir(out, k)
    return final.with_name(final.name + ".tmp") / EVENTS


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
    for p in tmp.iterdir() if tmp.is_dir() else ():   # a fresh temp folder but for the live event log
        if p.name == EVENTS:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()
    tmp.mkdir(parents=True, exist_ok=True)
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


__all__ = ["MapFrame", "rooms_json", "topology_json", "write_episode", "episode_done", "summarize",
           "format_table", "run_config_record"]
