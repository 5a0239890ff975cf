"""Batch runner end to end on a toy world with perfect ray sensing (ground-truth doors).

The toy environment stands in for ``roomseg_jax.sim.env`` in these tests: it moves agents with a
collision check and marks what straight rays from the robot see (90-degree view per step, full
circle per scan). It tests the runner's logic (topology, policy, batching, outputs, resume), not
the renderer.
"""

import json
import os
import sys

import numpy as np
import pytest
from helpers import STARTS, make_runner, toy_plan

from roomseg_jax.explore.run import slots
from roomseg_jax.config import Config, ConfigError, RunnerParams
from roomseg_jax.explore.types import EpisodeSpec

@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run1")
    runner = make_runner(out)
    res = runner.run()
    return out, res, runner


def test_episodes_find_the_rooms(first_run):
    out, res, runner = first_run
    assert len(res) == 3
    for r in res:
        assert r["termination"] == "all rooms explored", r
        assert r["precision"] >= 0.9 and r["recall"] >= 0.9, r
        assert r["coverage_ratio"] >= 0.9
        d = out / f"episode_{r['episode']}"
        labels = np.load(d / "labels.npy")
        assert labels.dtype == np.int32 and labels.shape == toy_plan()[0].shape
        topo = json.loads((d / "topology.json").read_text())
        assert len(topo["nodes"]) == 4
        rooms = json.loads((d / "rooms.json").read_text())
        assert len(rooms["rooms"]) == 4 and all(room["area_m2"] > 0 for room in rooms["rooms"])
        assert (d / "labels.yaml").is_file() and (d / "overlay.png").is_file()
        free = np.load(d / "map_free.npy")  # the map the exploration built, in the labels' frame
        assert free.dtype == bool and free.shape == labels.shape
        assert free[labels > 0].all() and free.sum() >= 0.9 * (~toy_plan()[0]).sum()


def test_same_seed_same_labels_and_graphs(first_run, tmp_path):
    out, _, _ = first_run
    make_runner(tmp_path).run()
    for k in range(3):
        a, b = out / f"episode_{k}", tmp_path / f"episode_{k}"
        np.testing.assert_array_equal(np.load(a / "labels.npy"), np.load(b / "labels.npy"))
        assert (a / "topology.json").read_text() == (b / "topology.json").read_text()


def test_compaction_changes_no_episode(tmp_path):
    """Shrinking the device batch as episodes end (here 3 slots -> 1 once the two sealed-in episodes
    are done, the last one moving from slot 1 to 0) gives every episode the same steps, trajectory,
    coverage, labels and topology as keeping the full batch, with fewer slot-steps."""
    runs = {}
    for compact in (True, False):
        runs[compact] = make_runner(tmp_path / str(compact), sealed=(0, 2), compact=compact, compact_min=1)
        res = runs[compact].run()
    assert sorted(r["steps"] for r in res)[-1] > 2 * sorted(r["steps"] for r in res)[-2]  # a long tail alone
    on, off = runs[True].meters.counts, runs[False].meters.counts
    assert on["compactions"] == 1 and off["compactions"] == 0
    assert on["agent_steps"] == off["agent_steps"] <= on["slot_steps"] < off["slot_steps"]
    for k in range(3):
        a, b = tmp_path / f"True/episode_{k}", tmp_path / f"False/episode_{k}"
        ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
        ma.pop("wall_s"), mb.pop("wall_s")
        assert ma == mb
        for name in ("trajectory.json", "coverage.json", "topology.json"):
            assert (a / name).read_text() == (b / name).read_text(), name
        np.testing.assert_array_equal(np.load(a / "labels.npy"), np.load(b / "labels.npy"))


def test_compaction_sizes():
    assert [slots.compact_size(n, 16, 4) for n in (9, 8, 5, 4, 3, 1)] == [16, 8, 8, 4, 4, 4]
    assert slots.compact_size(3, 4, 4) == 4 and slots.compact_size(1, 3, 1) == 1 and slots.compact_size(2, 3, 1) == 3
    m = RunnerParams().compact_min
    assert slots.batch_sizes(16, True, m) == [16, 8] and slots.batch_sizes(15, True, m) == [15]
    assert slots.batch_sizes(12, True, 1) == [12, 4, 2, 1]
    assert slots.batch_sizes(16, False, m) == [16]
    with pytest.raises(ValueError, match="compact_min"):
        RunnerParams(compact_min=0)


def test_resume_skips_finished_episodes(first_run, tmp_path):
    out, _, _ = first_run
    import shutil
    shutil.copytree(out / "episode_1", tmp_path / "episode_1")
    (tmp_path / "episode_2.tmp").mkdir()  # a half-written episode from a killed run
    res = make_runner(tmp_path).run()
    assert sorted(r["episode"] for r in res) == [0, 2]
    assert not (tmp_path / "episode_2.tmp").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_0", "episode_1", "episode_2"]


def test_step_budget_ends_an_episode(tmp_path):
    res = make_runner(tmp_path, starts=STARTS[:1], budget=30).run()
    assert res[0]["termination"] == "step budget" and res[0]["steps"] <= 30 + 12


def test_goals_reached_in_place_end_the_episode_stuck(tmp_path):
    """A policy that keeps choosing goals where the robot stands (each "reached" at once, no step
    spent) ends "stuck" after runner.max_unmoved goals, not never (soak: apartment 2036 seed 5
    episode 8 made thousands of such decisions, its step count frozen below the budget)."""
    from roomseg_jax.explore.policy.room_policy import RoomPolicy
    from roomseg_jax.explore.types import Goal, GoalKind

    class InPlace(RoomPolicy):
        calls = 0

        def select(self, ctx, region, frontier, dist, recompute):
            super().select(ctx, region, frontier, dist, recompute)   # the topology as usual
            InPlace.calls += 1
            if InPlace.calls > 200:   # without the bound: end, so that the test fails instead of hanging
                return Goal(GoalKind.DONE)
            return Goal(GoalKind.FRONTIER, np.asarray(ctx.robot_rc, np.float64).copy())

    runner = make_runner(tmp_path, starts=STARTS[:1], max_unmoved=5)
    runner.selector_factory = lambda spec, shape: InPlace(spec.start[:2], shape)
    (result,) = runner.run()
    assert result["termination"] == "stuck"
    assert InPlace.calls <= 5 + 1   # the first goal follows the start scan


def test_progress_hears_every_episode_and_every_agent_step(tmp_path):
    """The progress bar's feed (``roomseg run`` / ``demo``: episodes and steps): the episodes that
    finish and the agent-steps of every rollout, summing to the episodes' own step counts."""
    from roomseg_jax.commands._progress import EpisodeBar
    heard = {"episodes": 0, "steps": 0}

    def progress(episodes, steps=0):
        heard["episodes"] += episodes
        heard["steps"] += steps

    results = make_runner(tmp_path, budget=60).run(progress)
    assert heard == {"episodes": len(STARTS), "steps": sum(r["steps"] for r in results)} and heard["steps"] > 0
    import io
    text = io.StringIO()
    with EpisodeBar(total=3, file=text) as bar:
        bar(0, steps=40)
        bar(1, steps=2)
    assert bar.steps == 42 and "1/3" in text.getvalue() and "42 steps" in text.getvalue()


def test_the_paper_detector_is_the_default_door_source():
    assert Config().runner.door_source == "detector"
    with pytest.raises(ConfigError, match="door_source"):
        Config().replace({"runner.door_source": "oracle"})


def test_method_picks_the_selector():
    from roomseg_jax.baselines.exploration import FFDSelector, WFDSelector
    from roomseg_jax.methods import selector_factory
    cfg = Config()
    assert selector_factory("ours", cfg) is None  # the runner's RoomPolicy
    spec = EpisodeSpec(k=0, scene=0, start=np.array([10.0, 10.0, 0.0], np.float32))
    assert isinstance(selector_factory("wfd", cfg)(spec, (32, 32)), WFDSelector)
    assert isinstance(selector_factory("ffd", cfg)(spec, (32, 32)), FFDSelector)
    with pytest.raises(ValueError, match="method"):
        selector_factory("nbv", cfg)


def test_zero_budget_is_an_error():
    with pytest.raises(ConfigError, match="step_budget"):
        Config().replace({"runner.step_budget": 0})


# ----------------------------------------------------------------------------- CLI input checks
def small_map(tmp_path, size=(60, 80), name="m.png"):
    import cv2
    img = np.zeros(size, np.uint8)
    img[5:-5, 5:-5] = 255
    path = tmp_path / name
    cv2.imwrite(str(path), img)
    return str(path)


def run_cli(argv, capsys):
    from roomseg_jax import cli
    rc = cli.main(["run"] + argv)
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("case", ["unreadable", "zero_starts", "zero_budget", "gt_size", "start_in_wall",
                                  "doors_for_a_baseline"])
def test_bad_input_is_a_clear_error_before_work(case, tmp_path, capsys):
    m = small_map(tmp_path)
    out = tmp_path / "out"
    argv = {"unreadable": ["--map", str(tmp_path / "nope.png"), "--starts", "1"],
            "zero_starts": ["--map", m, "--starts", "0"],
            "zero_budget": ["--map", m, "--starts", "1", "--max-steps", "0"],
            "gt_size": ["--map", m, "--gt", small_map(tmp_path, (50, 50), "gt.png"), "--starts", "1"],
            "start_in_wall": ["--map", m, "--start", "0.1,0.1"],
            "doors_for_a_baseline": ["--map", m, "--method", "wfd", "--door-source", "gt"]}[case]
    if case == "unreadable":
        (tmp_path / "nope.png").write_bytes(b"not an image")
    rc, err = run_cli(argv + ["--out", str(out)], capsys)
    want = {"unreadable": "not a readable image", "zero_starts": "--starts must be at least 1",
            "zero_budget": "step budget", "gt_size": "must be the same size",
            "start_in_wall": "inside a wall", "doors_for_a_baseline": "does not apply to --method wfd"}[case]
    assert rc == 2 and want in err, err
    assert not out.exists()  # nothing was started


@pytest.mark.slow
def test_roomseg_run_end_to_end_with_the_detector(tmp_path, capsys):
    """`roomseg run --door-source detector` (the paper's pipeline: ray gaps, the torch detector with the
    committed weights, Eq. 2, pairing) on a procedural apartment with the real environment: the CONTRACT
    files exist, every output is finite and at least one room is found."""
    from roomseg_jax import cli
    out = tmp_path / "out"
    rc = cli.main(["run", "--map", "procedural:apartment:seed=3:clutter=0.3", "--starts", "1", "--seed", "0",
                   "--max-steps", "120", "--door-source", "detector", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    ep = out / "episode_0"
    for name in ("labels.npy", "labels.png", "labels.yaml", "topology.json", "metrics.json", "rooms.json"):
        assert (ep / name).is_file(), name
    from roomseg_jax.sim.maps_io import scene_from_spec
    labels = np.load(ep / "labels.npy")
    assert labels.dtype == np.int32 and labels.shape == scene_from_spec("procedural:apartment:seed=3:clutter=0.3").shape
    metrics = json.loads((ep / "metrics.json").read_text())
    assert metrics["steps"] <= 120 + 12 and 0 <= metrics["precision"] <= 1 and metrics["coverage_ratio"] > 0.1
    assert metrics["n_rooms_found"] >= 1 and (labels > 0).any()
    for key in ("precision", "recall", "coverage_ratio", "coverage_m2", "wall_s"):
        assert np.isfinite(metrics[key]), key
    # the same episode scored with the paper's door-only rooms: never more segments than the final rooms
    assert 0 <= metrics["door_only_precision"] <= 1 and 0 <= metrics["door_only_recall"] <= 1
    assert metrics["door_only_n_segments"] <= metrics["n_segments"]
    free = np.load(ep / "map_free.npy")
    assert free.dtype == bool and free.shape == labels.shape and free.any()
    assert json.loads((out / "config.json").read_text())["config"]["door_source"] == "detector"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 1


KILL_SCRIPT = """
import os, sys
sys.path.insert(0, {tests!r})
from helpers import make_runner
runner = make_runner({out!r}, budget=120)
runner.run(progress=lambda n, steps=0: os._exit(3) if n else None)  # killed right after the first episode is written
"""


@pytest.mark.slow
def test_killed_run_resumes_with_every_episode_exactly_once(tmp_path):
    import subprocess
    out = tmp_path / "run"
    tests = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, PYTHONPATH=os.path.dirname(tests))
    proc = subprocess.run([sys.executable, "-c", KILL_SCRIPT.format(tests=tests, out=str(out))], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 3, proc.stderr[-2000:]
    first = sorted(p.name for p in out.iterdir() if not p.name.endswith(".tmp"))
    assert len(first) == 1
    res = make_runner(out, budget=120).run()
    assert sorted(r["episode"] for r in res) == sorted(set(range(3)) - {int(first[0].split("_")[1])})
    assert sorted(p.name for p in out.iterdir()) == ["episode_0", "episode_1", "episode_2"]


def test_collision_marks_are_cleared_after_a_missed_route_or_a_goal_without_moves():
    import numpy as np

    from roomseg_jax.explore.run.runner import clear_collision_marks
    from roomseg_jax.explore.types import Goal, GoalKind
    rc = np.array([5.0, 5.0])
    frontier, room = Goal(GoalKind.FRONTIER, rc), Goal(GoalKind.NEXT_ROOM, rc, (rc,))
    assert not clear_collision_marks(None, False, 0)
    assert not clear_collision_marks(frontier, True, 0) and not clear_collision_marks(room, True, 3)
    assert clear_collision_marks(frontier, False, 0) and not clear_collision_marks(frontier, False, 7)
    assert clear_collision_marks(room, False, 7)                        # a missed route to a room
    assert clear_collision_marks(Goal(GoalKind.ESCAPE, rc), False, 7)  # a missed way back
