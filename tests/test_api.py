"""The Python API (``roomseg_jax.api`` behind ``import roomseg_jax``): the README example runs,
``explore`` goes through the run command's runner and writes a run's episode files, at any resolution."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest

import roomseg_jax as rs
from roomseg_jax.export.writer import RESULT_FILES
from roomseg_jax.maps import GridMap

README = Path(__file__).resolve().parent.parent / "README.md"
CONFIG = {"runner.door_source": "gt", "runner.step_budget": 300}
RUN_ONLY = {"trajectory.json", "coverage.json"}     # what an exploration adds to a result's files


def hall(scale: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(free, gt) at 5 cm / scale: the README's hall of two rooms and a 0.9 m door."""
    f = np.zeros((62 * scale, 104 * scale), bool)
    f[2 * scale:60 * scale, 2 * scale:102 * scale] = True
    f[:, 51 * scale:53 * scale] = False
    f[22 * scale:40 * scale, 51 * scale:53 * scale] = True
    gt = np.where(f, 1, 0).astype(np.int32)
    gt[:, 52 * scale:][f[:, 52 * scale:]] = 2
    gt[22 * scale:40 * scale, 51 * scale:53 * scale] = 0       # the annotator's cut across the door
    return f, gt


@pytest.fixture(scope="module")
def explored(tmp_path_factory):
    f, gt = hall()
    m = GridMap(f, 0.05, (1.0, 2.0), gt=gt, source="hall", kind="ros")
    out = tmp_path_factory.mktemp("run")
    (episode,) = rs.explore(m, starts=1, config=CONFIG, out=out)
    return m, episode, out


def test_face_is_lazy_and_curated():
    from roomseg_jax import api
    assert rs.segment is api.segment and rs.load_map is api.load_map
    import roomseg_jax.explore.run.runner  # noqa: F401  (the package of the same name, now loaded)
    assert callable(rs.explore) and rs.explore.run.runner.BatchRunner    # the package, callable as api.explore
    assert {"load_map", "segment", "explore", "write", "query", "GridMap", "Segmentation"} <= set(rs.__all__)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        rs.nope


def test_explore_result(explored):
    m, ep, out = explored
    assert ep.labels.shape == m.shape and ep.metrics["termination"] == "all rooms explored"
    assert ep.metrics["precision"] > 0.9 and ep.metrics["recall"] > 0.9 and len(ep.rooms) == 2
    (door,) = ep.boundaries
    assert door.kind == "door" and sorted(door.rooms) == [1, 2] and sorted(ep.graph.edges()) == [(1, 2)]
    assert ep.topology is not None and len(ep.extra["trajectory.json"]["rc"]) > 0


def test_explore_writes_a_superset_of_the_run_episode(explored, tmp_path):
    m, ep, out = explored
    episode_files = {p.name for p in (out / "episode_0").iterdir()}
    # the writer's names; a run's episode also has its event log, which the typed result does not carry
    assert episode_files - RUN_ONLY - {"events.jsonl"} == set(RESULT_FILES) - {"rooms.geojson"}
    assert "events.jsonl" in episode_files
    written = set(rs.write(ep, tmp_path / "w"))
    assert written == set(RESULT_FILES) | RUN_ONLY
    assert (np.load(tmp_path / "w" / "labels.npy") == np.load(out / "episode_0" / "labels.npy")).all()
    import json
    run_rec = json.loads((out / "episode_0" / "rooms.json").read_text())
    ours = json.loads((tmp_path / "w" / "rooms.json").read_text())
    assert set(run_rec) <= set(ours)                                   # every key a run's rooms.json has
    assert set(run_rec["rooms"][0]) <= set(ours["rooms"][0]) and set(run_rec["doors"][0]) <= set(ours["doors"][0])
    for theirs, mine in zip(run_rec["doors"], ours["doors"]):          # the same doors, in metres
        assert np.allclose(theirs["ends"], mine["ends"], atol=1e-3) and theirs["kind"] == mine["kind"]


def test_explore_at_another_resolution_gives_the_same_rooms(explored):
    """A 2.5 cm copy of the map is the same working map: the same episode, labels back on its grid."""
    m, ep, _ = explored
    f, gt = hall(2)
    fine = GridMap(f, 0.025, (1.0, 2.0), gt=gt, source="hall-fine", kind="ros")
    (ep2,) = rs.explore(fine, starts=1, config=CONFIG)
    assert ep2.labels.shape == f.shape
    assert (ep2.labels[1::2, 1::2] == ep.labels).mean() > 0.99
    assert ep2.metrics["termination"] == ep.metrics["termination"]


def test_readme_example_runs(explored, tmp_path, monkeypatch):
    text = README.read_text()
    code = re.search(r"<!-- api-example -->\n```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(code, "README.md", "exec"), {})
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("[") and "('door', (1, 2))" in lines[0]
    assert lines[1] == "1" and lines[2].split()[0] in ("all", "rooms", "step", "stuck")
    assert (tmp_path / "out" / "rooms.geojson").is_file()
