"""The soak's bookkeeping (experiments/soak.py) on synthetic run folders: no episode is run here."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import soak


def _episode(run, k, metrics_id=None, labels_dtype=np.int32, **metrics):
    d = run / f"episode_{k}"
    d.mkdir(parents=True)
    np.save(d / "labels.npy", np.arange(12, dtype=labels_dtype).reshape(3, 4))
    (d / "metrics.json").write_text(json.dumps({"episode": k if metrics_id is None else metrics_id,
                                                "termination": "done", "precision": 0.9, **metrics}))
    (d / "topology.json").write_text(json.dumps({"nodes": [{"id": 0, "seed": [1.0, 2.0]}], "links": []}))
    (d / "trajectory.json").write_text(json.dumps({"rc": [[1.5, 2.5]]}))
    return d


@pytest.fixture
def run(tmp_path):
    run = tmp_path / "run"
    for k in range(3):
        _episode(run, k)
    (run / "summary.json").write_text(json.dumps({"episodes": 3, "expected": 3}))
    return run


def test_clean_run_passes(run):
    once = soak.check_exactly_once(run, 3)
    assert once["ok"] and once["folders"] == 3
    assert soak.find_nans(run) == []
    assert soak.terminations(run) == {"done": 3}
    assert soak.summary_count(run) == 3


def test_missing_extra_duplicate_and_tmp_are_caught(run):
    assert soak.check_exactly_once(run, 4)["missing"] == [3]
    _episode(run, 5)
    assert soak.check_exactly_once(run, 3)["extra"] == [5]
    (run / "episode_03").mkdir()                                   # a second folder for one id
    _episode(run, "01")
    res = soak.check_exactly_once(run, 3)
    assert not res["ok"] and ["episode_01", "episode_1"] in res["duplicates"]
    (run / "episode_4.tmp").mkdir()
    assert soak.check_exactly_once(run, 3)["tmp"] == ["episode_4.tmp"]


def test_metrics_id_twice_is_caught(tmp_path):
    run = tmp_path / "run"
    _episode(run, 0)
    _episode(run, 1, metrics_id=0)
    res = soak.check_exactly_once(run, 2)
    assert not res["ok"] and res["duplicate_metric_ids"] == [0] and res["bad_ids"] == ["episode_1: metrics episode 0"]


def test_nan_is_found_in_json_and_arrays(run):
    m = run / "episode_1" / "metrics.json"
    m.write_text(m.read_text().replace("0.9", "NaN"))
    t = run / "episode_2" / "topology.json"
    t.write_text(json.dumps({"nodes": [{"id": 0, "seed": [float("nan"), 2.0]}]}))
    np.save(run / "episode_0" / "coverage_series.npy", np.array([0.1, np.nan]))
    found = soak.find_nans(run)
    assert "episode_1/metrics.json: $.precision" in found
    assert "episode_2/topology.json: $.nodes[0].seed[0]" in found
    assert any(f.startswith("episode_0/coverage_series.npy") for f in found)


def test_float_labels_are_reported(tmp_path):
    run = tmp_path / "run"
    _episode(run, 0, labels_dtype=np.float32)
    assert soak.find_nans(run) == ["episode_0/labels.npy: dtype float32, expected int32"]


def test_rewrites_and_comparison(run, tmp_path):
    before = soak.episode_stamps(run)
    assert soak.check_rewrites([before], soak.episode_stamps(run)) == []
    other = tmp_path / "other"
    for k in range(3):
        _episode(other, k)
    assert soak.compare_runs(run, other, 3)["identical"]
    (other / "episode_2" / "trajectory.json").write_text(json.dumps({"rc": [[1.5, 2.6]]}))
    res = soak.compare_runs(run, other, 3)
    assert res["differing"] == ["episode_2/trajectory.json"] and res["metrics_identical"]


def test_memory_trend_slope():
    jobs = [dict(group="a", peak_rss_mb=p) for p in (100.0, 110.0, 120.0)] + [dict(group="b", peak_rss_mb=50.0)]
    trend = soak.memory_trend(jobs)
    assert trend["a"]["slope_mb_per_job"] == pytest.approx(10.0) and trend["b"]["slope_mb_per_job"] is None


def test_plan_reaches_the_episodes():
    jobs = soak.plan_jobs(500, 0, (150, 200), 0.4)
    assert sum(j.starts for j in jobs) == 500
    assert {j.batch for j in jobs} == {1, 4, 16} and {j.kind for j in jobs} == {"apartment", "office"}
    assert any(j.kills for j in jobs) and all(150 <= j.max_steps <= 200 for j in jobs)
    assert jobs == soak.plan_jobs(500, 0, (150, 200), 0.4)
