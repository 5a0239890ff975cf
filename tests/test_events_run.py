"""A run's ``events.jsonl`` per episode (issue 42 item 5): written by the runner through one callback,
consistent with the episode's metrics and topology, and observation only (the golden episodes'
hashes are checked by tests/test_golden.py)."""

from __future__ import annotations

import json

import pytest

from roomseg_jax.cli import main as roomseg
from roomseg_jax.export.events import KINDS, read_events


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("events_run")
    assert roomseg(["run", "--map", "procedural:apartment:seed=105", "--starts", "2", "--seed", "4",
                    "--door-source", "gt", "--max-steps", "300", "--out", str(out)]) in (0, None)
    return out


def _episodes(out):
    return sorted(p for p in out.glob("episode_*") if p.is_dir())


def test_every_episode_has_its_events_and_no_temp_folder_is_left(run_dir):
    eps = _episodes(run_dir)
    assert [p.name for p in eps] == ["episode_0", "episode_1"]
    for ep in eps:
        assert (ep / "events.jsonl").is_file()


def test_the_log_ends_on_a_stop_with_the_metrics_termination(run_dir):
    for ep in _episodes(run_dir):
        events = read_events(ep / "events.jsonl")
        metrics = json.loads((ep / "metrics.json").read_text())
        assert [e.kind for e in events].count("stop") == 1
        assert events[-1].kind == "stop" and events[-1].reason == metrics["termination"]
        assert events[-1].step == metrics["steps"]
        assert all(e.episode == metrics["episode"] for e in events)
        assert {e.kind for e in events} <= set(KINDS)


def test_steps_never_go_back_and_goals_follow_each_other(run_dir):
    for ep in _episodes(run_dir):
        events = read_events(ep / "events.jsonl")
        steps = [e.step for e in events]
        assert steps == sorted(steps)
        goals = [e for e in events if e.kind == "goal_chosen"]
        assert goals, "an episode of 300 steps chooses goals"
        # one goal a scan: each after the previous one's steps
        assert all(a.step < b.step for a, b in zip(goals, goals[1:]))
        assert all(g.detail["kind"] in ("frontier", "escape", "next_room", "done") for g in goals)


def test_rooms_and_doors_match_the_topology(run_dir):
    for ep in _episodes(run_dir):
        events = read_events(ep / "events.jsonl")
        topo = json.loads((ep / "topology.json").read_text())
        nodes = {n["id"]: n for n in topo["nodes"]}
        doors = {link["door"]: link for link in topo["links"]}
        entered = [e.room for e in events if e.kind == "room_entered"]
        closed = [e.room for e in events if e.kind == "room_closed"]
        assert entered[0] == 0 and events[0].kind == "room_entered" and events[0].step == 0
        # a room that is explored in the topology was closed; the exploring one was entered last
        for n, node in nodes.items():
            if node["status"] == "explored":
                assert n in closed, f"node {n} explored but never closed"
            if node["status"] == "exploring":
                assert n == entered[-1]
        found = {e.door: e for e in events if e.kind in ("door_found", "passage_cut")}
        for k, link in doors.items():   # every door of the final map was found (or cut) once, where it lies
            assert k in found, f"door {k} of topology.json has no event"
            e = found[k]
            assert (e.kind == "door_found") == (link["kind"] == "door")
            mid = [(a + b) / 2 for a, b in zip(*link["door_ends"])]
            assert e.xy == pytest.approx(tuple(mid), abs=1e-3)
