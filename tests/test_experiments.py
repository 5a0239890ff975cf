"""Smoke configurations of the experiment scripts (small, but the real code path end to end)."""

from __future__ import annotations

import csv

import pytest


@pytest.mark.data
def test_table1_quick(ipa_maps_dir, tmp_path):
    from experiments import table1_segmentation as t1
    assert t1.main(["--quick", "--maps", "lab_ipa", "--out", str(tmp_path), "--no-progress"]) == 0
    md = (tmp_path / "table1_offline.md").read_text()
    rows = list(csv.DictReader(open(tmp_path / "table1_offline.csv")))
    published = 2 if t1.anchors.anchors_dir() is not None else 0   # MAORIS (plain) and DuDe (furnished)
    assert len(rows) == 2 * len(t1.METHODS) + published  # plain + furnished per method
    assert {r["fold"] for r in rows} == {"A"}
    assert "Command: `python -m experiments.table1_segmentation --quick --maps lab_ipa" in md
    assert "Seed: 0" in md
    for r in rows:  # every CSV score appears in the Markdown table
        assert 0.0 <= float(r["precision"]) <= 1.0 and 0.0 <= float(r["recall"]) <= 1.0
        assert f"{100 * float(r['precision']):.1f} / {100 * float(r['recall']):.1f}" in md


def test_table1_refuses_unknown_maps(ipa_maps_dir, tmp_path, capsys):
    from experiments import table1_segmentation as t1
    assert t1.main(["--maps", "atlantis", "--out", str(tmp_path)]) == 2
    assert "atlantis" in capsys.readouterr().err


# ---- the exploration experiments: aggregation of episode outputs (runner-independent) ----

def _write_episode(run_dir, k, steps, ratios, wall_s=1.0):
    import json
    d = run_dir / f"episode_{k}"
    d.mkdir(parents=True)
    (d / "metrics.json").write_text(json.dumps(dict(episode=k, steps=steps[-1], wall_s=wall_s,
                                                    coverage_ratio=ratios[-1], coverage_m2=30 * ratios[-1])))
    (d / "coverage.json").write_text(json.dumps(dict(steps=steps, ratio=ratios, area_m2=[30 * r for r in ratios])))


def test_coverage_curves_hold_the_last_value_and_band_is_symmetric(tmp_path):
    import numpy as np
    from experiments._episodes import confidence_band, coverage_curves, load_episodes
    _write_episode(tmp_path, 0, [12, 50, 100], [0.2, 0.5, 0.9])
    _write_episode(tmp_path, 1, [12, 80], [0.4, 0.7])
    (tmp_path / "episode_2.tmp").mkdir()  # an unfinished episode is ignored
    eps = load_episodes(tmp_path)
    assert [e["episode"] for e in eps] == [0, 1]
    grid = np.array([0, 12, 60, 100, 200])
    c = coverage_curves(eps, grid)
    np.testing.assert_allclose(c, [[0, 0.2, 0.5, 0.9, 0.9], [0, 0.4, 0.4, 0.7, 0.7]])
    mean, lo, hi = confidence_band(c)
    np.testing.assert_allclose(mean, c.mean(0))
    np.testing.assert_allclose(hi - mean, mean - lo)
    assert (lo <= mean).all()


def test_load_episodes_refuses_an_empty_run(tmp_path):
    from experiments._episodes import load_episodes
    with pytest.raises(FileNotFoundError, match="no finished episode"):
        load_episodes(tmp_path)


def test_table2_rows_and_markdown(tmp_path):
    from experiments._episodes import load_episodes
    from experiments.table2_exploration import markdown, summarise
    rows = []
    for method, (steps, cov) in dict(ours=(300, 0.90), wfd=(400, 0.91), ffd=(350, 0.85)).items():
        d = tmp_path / method
        _write_episode(d, 0, [12, steps], [0.3, cov])
        _write_episode(d, 1, [12, steps + 20], [0.3, cov - 0.02])
        rows.append(summarise("toy", method, load_episodes(d)))
    assert rows[0]["steps"] == 310 and abs(rows[0]["coverage_ratio"] - 0.89) < 1e-12
    md = markdown(rows, ["ours", "wfd", "ffd"], "python -m experiments.table2_exploration --maps toy", 0, 2)
    assert "| toy | ours | 2 | 89.0 (1.4) | 26.70 | 310 | 300 (1) | 1.0 |" in md   # one episode reached 90 %
    assert "| toy | ffd | 2 | 84.0 (1.4) | 25.20 | 360 | - (0) | 1.0 |" in md
    assert "| ours | 89.0 | 26.70 | 310 | - (0) | 1.0 |" in md   # no scene where every episode reached it
    assert "Ours vs WFD: coverage -1.0 points, 24.4 % fewer steps" in md


def test_steps_to_a_coverage_ratio_is_the_first_scan_at_or_above_it():
    from experiments.table2_exploration import steps_to
    ep = dict(coverage=dict(steps=[12, 50, 90, 140], ratio=[0.3, 0.85, 0.9, 0.95]))
    assert steps_to(ep) == 90 and steps_to(ep, 0.86) == 90 and steps_to(ep, 0.3) == 12
    assert steps_to(ep, 0.99) is None and steps_to({}) is None


def test_fig4_plot_writes_a_png(tmp_path):
    from experiments._episodes import load_episodes
    from experiments.fig4_coverage import curves_for, plot
    for method in ("ours", "wfd"):
        _write_episode(tmp_path / method, 0, [12, 100], [0.3, 0.9])
        _write_episode(tmp_path / method, 1, [12, 150], [0.2, 0.8])
    grid, bands = curves_for({m: load_episodes(tmp_path / m) for m in ("ours", "wfd")}, n_points=50)
    assert grid[-1] == 150 and set(bands) == {"ours", "wfd"}
    plot({"toy": (grid, bands)}, tmp_path / "fig.png", "test")
    assert (tmp_path / "fig.png").stat().st_size > 1000


@pytest.mark.slow
def test_table2_and_fig4_quick_with_the_runner(ipa_maps_dir, tmp_path):
    from experiments import fig4_coverage, table2_exploration
    common = ["--quick", "--methods", "wfd", "--starts", "1", "--run-arg=--max-steps", "--run-arg=24",
              "--runs", str(tmp_path / "runs"), "--out", str(tmp_path)]
    assert table2_exploration.main(common) == 0
    md = (tmp_path / "table2_exploration.md").read_text()
    assert "| wfd | 1 |" in md and "--max-steps" in md
    assert fig4_coverage.main(common) == 0  # reuses the same episodes
    assert (tmp_path / "fig4_coverage.png").is_file()


def test_sweep_grid_parsing():
    from experiments.sweep import parse_grid
    assert parse_grid(["a=1,2", "b=x"]) == [dict(a=1, b="x"), dict(a=2, b="x")]
    assert parse_grid(["eps=0.5"]) == [dict(eps=0.5)]
    assert parse_grid(["env.slide=false,True"]) == [{"env.slide": False}, {"env.slide": True}]
    with pytest.raises(ValueError, match="NAME=V1"):
        parse_grid(["a"])


@pytest.mark.data
def test_sweep_offline_quick(ipa_maps_dir, tmp_path):
    import csv as _csv
    from experiments import sweep
    assert sweep.main(["--method", "morphological", "--grid", "upper_m2=30,47", "--maps", "lab_ipa",
                       "--out", str(tmp_path), "--no-progress"]) == 0
    rows = list(_csv.DictReader(open(tmp_path / "sweep_morphological.csv")))
    assert [r["upper_m2"] for r in rows] == ["30", "47"]
    assert "Command: `python -m experiments.sweep --method morphological" in (tmp_path / "sweep_morphological.md").read_text()


def test_table1_markdown_with_an_active_column():
    from experiments.table1_segmentation import markdown
    rows = []
    for meth, p in (("voronoi", 0.90), ("distance", 0.85), ("active", 0.97)):
        for variant, dp in (("plain", 0.0), ("furnished", -0.01)):
            rows.append(dict(map="a", variant=variant, method=meth, precision=p + dp, recall=0.9,
                             precision_area=p, recall_area=0.9))
    md = markdown(rows, ["voronoi", "distance", "active"], ["a"], "cmd", 3)
    assert md.startswith("# Table I: room segmentation")
    assert "| a | - | 90.0 / 90.0 | 89.0 / 90.0 | 85.0 / 90.0 | 84.0 / 90.0 | 97.0 / 90.0 | 96.0 / 90.0 |" in md
    assert "Active, furnished: precision 96.0, recall 90.0 (precision furnished minus plain -1.0 points)" in md
    assert "best offline precision on the complete furnished maps: voronoi 89.0 -> difference +7.0 points" in md
    assert "best offline recall on the complete furnished maps: voronoi 90.0 -> difference +0.0 points" in md


def test_table1_markdown_with_the_active_method_on_furnished_maps_only():
    from experiments.table1_segmentation import markdown
    rows = [dict(map="a", variant=v, method="voronoi", precision=0.9, recall=0.8, precision_area=0.9,
                 recall_area=0.8) for v in ("plain", "furnished")]
    rows.append(dict(map="a", variant="furnished", method="active", precision=0.95, recall=0.85,
                     precision_area=0.95, recall_area=0.85))
    md = markdown(rows, ["voronoi", "active"], ["a"], "cmd", 0)
    assert "| a | - | 90.0 / 80.0 | 90.0 / 80.0 | - | 95.0 / 85.0 |" in md
    assert "| **mean** | 1 maps | **90.0 / 80.0** | **90.0 / 80.0** | - | **95.0 / 85.0** |" in md
    assert "Active, furnished: precision 95.0, recall 85.0; best offline precision" in md
    assert "| active |" not in md  # no furnished-minus-plain row without the plain run


@pytest.mark.slow
def test_table1_active_quick_with_the_runner(ipa_maps_dir, tmp_path):
    from experiments import table1_segmentation as t1
    assert t1.main(["--maps", "lab_ipa", "--methods", "voronoi", "--active", "1", "--run-arg=--max-steps",
                    "--run-arg=24", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path), "--no-progress"]) == 0
    md = (tmp_path / "table1_segmentation.md").read_text()
    assert "Active, furnished" in md and "active doors only furnished P / R" in md


def test_passages_procedural_scores_the_rule_on_wall_only_maps(capsys):
    from experiments import passages_procedural as pp
    assert pp.seeds_of("101-103,110") == [101, 102, 103, 110]
    assert pp.main(["--seeds", "101"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("apartment x 1 (clutter 0.3) defaults: P ") and "segments" in line


def test_start_sweep_rows_summary_and_picture(tmp_path):
    """Issue 40's start sweep from finished episodes: a row per start, false stops counted and marked."""
    import json

    import cv2
    import numpy as np

    from experiments import start_sweep as ss
    from roomseg_jax.explore.types import MapFrame
    for k, (cov, term, fb) in enumerate([(0.99, "all rooms explored", 0), (0.40, "all rooms explored", 0),
                                         (0.60, "unexplored space left", 2)]):
        d = tmp_path / "run" / f"episode_{k}"
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps(dict(episode=k, coverage_ratio=cov, termination=term, steps=100 + k,
                                                        wall_s=1.0, stop_fallbacks=fb, unexplored_left_m2=1.5 * fb)))
    starts = np.array([[10.5, 10.5, 0.0], [20.5, 30.5, 1.0], [30.5, 50.5, 2.0]], np.float32)
    rows = ss.rows_of(tmp_path / "run", starts, MapFrame(40, 60))
    assert [r["start"] for r in rows] == [0, 1, 2] and rows[1]["x_m"] == pytest.approx(30.5 * 0.05)
    assert [ss.false_stop(r) for r in rows] == [False, True, False] and rows[2]["fallback_fired"] == 1
    line = ss.summary_line("m", rows, 4)
    assert "3 / 4 episodes" in line and "min 40.0 %" in line and "median 60.0 %" in line
    assert "all rooms explored: 2, unexplored space left: 1" in line and "false stops" in line and line.endswith("1")
    ss.picture(np.ones((40, 60), bool), rows, tmp_path / "m.png")
    img = cv2.imread(str(tmp_path / "m.png"))
    assert img is not None and img.shape[2] == 3
    opts = ss.start_options(starts[:1], MapFrame(40, 60))
    assert opts[0] == "--start" and opts[1].split(",")[:2] == ["0.5250", "1.4750"]
