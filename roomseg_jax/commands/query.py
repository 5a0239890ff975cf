"""``roomseg query OUT --point X,Y | --room ID``: the room at a map-frame point (or room ID) of a
result folder (``roomseg segment``'s ``--out``, or a run's ``episode_<k>/``), its neighbours and the
doors / passages between them (``export.query``). Reads JSON and one array: no jax.
"""

from __future__ import annotations

import json
import math

from roomseg_jax.commands._validate import UsageError


def add_arguments(p) -> None:
    p.add_argument("out", help="a result folder: roomseg segment --out, or a run's episode_<k>/")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--point", metavar="X,Y", help="a map-frame point in metres (the map_server frame)")
    which.add_argument("--room", type=int, metavar="ID", help="a room id of labels.npy / rooms.json")
    p.add_argument("--json", action="store_true", help="print the answer as JSON")


def _point(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(v) for v in parts)
    except ValueError:
        raise UsageError(f"--point {text!r}: expected X,Y in metres, e.g. --point 2.5,-1.0") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UsageError(f"--point {text!r}: expected finite numbers")
    return x, y


def main(args) -> int:
    from roomseg_jax.export.query import format_answer, query
    point = _point(args.point) if args.point is not None else None
    try:
        ans = query(args.out, point=point, room=args.room)
    except (OSError, ValueError) as e:
        raise UsageError(f"{'--room ' + str(args.room) if args.room is not None else args.out}: "
                         f"{' '.join(str(e).split())}") from None
    print(json.dumps(ans, indent=1) if args.json else format_answer(ans))
    return 0
