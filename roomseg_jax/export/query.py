"""Questions a written result answers (``roomseg query OUT --point X,Y | --room ID``): which room is at
a map-frame point, which rooms are next to it, and the doors and passages between them.

Reads ``rooms.json`` (frame: ``resolution``, ``origin``) and ``labels.npy`` of a result folder, one
written by ``roomseg segment`` or a run's ``episode_<k>/``; the map-frame point (x, y) metres lies in
cell row = floor(H - (y - oy) / res), col = floor((x - ox) / res) (map_server frame).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def _result(out) -> tuple[dict, np.ndarray]:
    out = Path(out)
    rooms, labels = out / "rooms.json", out / "labels.npy"
    if not rooms.is_file() or not labels.is_file():
        episodes = sorted(p.name for p in out.glob("episode_*") if p.is_dir()) if out.is_dir() else []
        hint = f"; it holds a run: query one episode, e.g. {out / episodes[0]}" if episodes else ""
        raise FileNotFoundError(f"{out}: not a result folder (rooms.json and labels.npy expected){hint}")
    return json.loads(rooms.read_text()), np.load(labels)


def room_at(record: dict, labels: np.ndarray, x: float, y: float) -> int:
    """Room id at map-frame (x, y) metres (0: no room, or outside the map)."""
    res, (ox, oy) = float(record["resolution"]), record["origin"][:2]
    row = math.floor(labels.shape[0] - (y - oy) / res)
    col = math.floor((x - ox) / res)
    if 0 <= row < labels.shape[0] and 0 <= col < labels.shape[1]:
        return int(labels[row, col])
    return 0


def query(out, point=None, room=None) -> dict:
    """{"room": its rooms.json entry or None, "point": [x, y] when asked, "neighbours": their entries,
    "doors": the doors / passages between the room and each neighbour}. ``point`` (x, y) metres or
    ``room`` an id; ValueError for neither, both or an unknown id."""
    if (point is None) == (room is None):
        raise ValueError("ask for exactly one of point=(x, y) or room=ID")
    record, labels = _result(out)
    by_id = {r["id"]: r for r in record["rooms"]}
    if point is not None:
        x, y = (float(v) for v in point)
        room = room_at(record, labels, x, y)
        if room not in by_id:
            return dict(point=[x, y], room=None, neighbours=[], doors=[])
    elif int(room) not in by_id:
        raise ValueError(f"no room {room} in {out}; rooms are {', '.join(str(i) for i in sorted(by_id)) or 'none'}")
    r = by_id[int(room)]
    doors = [d for d in record.get("doors", []) if r["id"] in d["rooms"]
             and any(o in r["neighbours"] for o in d["rooms"] if o != r["id"])]
    ans = dict(room=r, neighbours=[by_id[n] for n in r["neighbours"] if n in by_id], doors=doors)
    if point is not None:
        ans["point"] = [x, y]
    return ans


def format_answer(ans: dict) -> str:
    """The printed form of :func:`query`'s answer."""
    where = f" at ({ans['point'][0]:g}, {ans['point'][1]:g})" if "point" in ans else ""
    r = ans["room"]
    if r is None:
        return f"no room{where}"
    lines = [f"room {r['id']}{where}: {r['area_m2']:.2f} m2, centre ({r.get('centre', r['centroid'])[0]:.2f}, "
             f"{r.get('centre', r['centroid'])[1]:.2f})",
             f"neighbours: {', '.join(str(n['id']) for n in ans['neighbours']) or 'none'}"]
    for d in ans["doors"]:
        other = [o for o in d["rooms"] if o != r["id"]]
        (x0, y0), (x1, y1) = d["ends"]
        lines.append(f"{d['kind']} {d['id']} to room {other[0] if other else '?'}: width {d['width_m']:.2f} m, "
                     f"ends ({x0:.2f}, {y0:.2f}) - ({x1:.2f}, {y1:.2f})")
    return "\n".join(lines)


__all__ = ["query", "room_at", "format_answer"]
