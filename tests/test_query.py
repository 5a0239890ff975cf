"""``roomseg query OUT --point X,Y | --room ID`` and ``export.query.query``: the room at a map-frame
point, its neighbours and the doors between them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from roomseg_jax import api
from roomseg_jax.cli import main as roomseg
from roomseg_jax.maps import GridMap

ORIGIN = (5.0, -2.0)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """Three rooms in a row (0.05 m, origin (5, -2)): doors 1-2 and 2-3; room 1 spans x 5.1..7.6."""
    f = np.zeros((50, 160), bool)
    f[2:48, 2:158] = True
    for c in (52, 106):
        f[:, c:c + 2] = False
        f[18:34, c:c + 2] = True
    folder = tmp_path_factory.mktemp("q") / "res"
    api.write(api.segment(GridMap(f, 0.05, ORIGIN, source="row"), "distance"), folder)
    return folder


def test_point_gives_room_neighbours_and_doors(out):
    # x = 5 + 20 cells * 0.05 (room 1), y = -2 + (50 - 25) * 0.05 (the middle row)
    ans = api.query(out, point=(6.0, -0.75))
    assert ans["room"]["id"] == 1 and [n["id"] for n in ans["neighbours"]] == [2]
    assert len(ans["doors"]) == 1 and sorted(ans["doors"][0]["rooms"]) == [1, 2]
    mid = api.query(out, point=(5.0 + 80 * 0.05, -0.75))
    assert mid["room"]["id"] == 2 and [n["id"] for n in mid["neighbours"]] == [1, 3] and len(mid["doors"]) == 2
    assert api.query(out, point=(100.0, 100.0))["room"] is None          # outside the map
    assert api.query(out, room=3)["neighbours"][0]["id"] == 2


def test_cli_prints_the_answer(out, capsys):
    assert roomseg(["query", str(out), "--point", "6.0,-0.75"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("room 1 at (6, -0.75)") and "neighbours: 2" in text and "door" in text
    assert roomseg(["query", str(out), "--room", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["room"]["id"] == 2


def test_cli_errors(out, tmp_path, capsys):
    assert roomseg(["query", str(out), "--point", "six,1"]) == 2
    assert "--point 'six,1': expected X,Y in metres" in capsys.readouterr().err
    assert roomseg(["query", str(out), "--room", "9"]) == 2
    assert "no room 9" in capsys.readouterr().err
    (tmp_path / "episode_0").mkdir()
    assert roomseg(["query", str(tmp_path), "--room", "1"]) == 2
    assert "query one episode, e.g." in capsys.readouterr().err


def test_query_imports_no_jax(out):
    import subprocess
    import sys
    code = (f"import sys; from roomseg_jax.cli import main; main(['query', {str(out)!r}, '--room', '1']); "
            "print('jax' in sys.modules, 'torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "False False"
