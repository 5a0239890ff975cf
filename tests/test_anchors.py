"""experiments.folds and experiments.anchors: the fixed folds and the published segmentations as
Table I rows (issue 41)."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from experiments import anchors, folds
from experiments import table1_segmentation as t1


def test_the_folds_split_the_13_maps():
    assert len(folds.ALL_MAPS) == 13 and not set(folds.FOLD_A) & set(folds.FOLD_B)
    assert set(folds.FOLD_A) | set(folds.FOLD_B) == set(folds.ALL_MAPS)
    assert folds.fold_of("lab_f_scan") == "A" and folds.fold_of("office_g") == "B"
    assert folds.maps_of("B") == folds.FOLD_B and folds.maps_of("all") == folds.ALL_MAPS
    with pytest.raises(ValueError, match="'atlantis' is in no fold"):
        folds.fold_of("atlantis")
    with pytest.raises(ValueError, match="fold must be A, B or all"):
        folds.maps_of("C")


def test_anchor_labels_one_id_per_colour(tmp_path):
    img = np.zeros((20, 30, 3), np.uint8)
    img[2:8, 2:10] = (10, 200, 30)
    img[10:18, 2:10] = (10, 200, 31)
    img[2:18, 15:28] = 7                                  # a gray level is a room too
    cv2.imwrite(str(tmp_path / "a.png"), img)
    labels = anchors.anchor_labels(tmp_path / "a.png", np.zeros((20, 30), np.int32))
    assert labels.dtype == np.int32 and (labels[img.sum(-1) == 0] == 0).all()
    assert len(np.unique(labels[img.sum(-1) > 0])) == 3 and labels.min() == 0
    with pytest.raises(ValueError, match="a.png is 30x20 px but the map its ground truth is 5x5 px"):
        anchors.anchor_labels(tmp_path / "a.png", np.zeros((5, 5), np.int32))


@pytest.mark.data
def test_the_published_scores_come_out(ipa_maps_dir):
    d = anchors.anchors_dir()
    if d is None:
        pytest.skip(anchors.missing_message())
    rows = {(r["map"], r["method"]): r for r in t1.evaluate_anchors(ipa_maps_dir, d, ["NLB", "office_g"])}
    # the anchors README's scores (Bormann et al. per-room means)
    assert round(100 * rows["NLB", "MAORIS (published)"]["precision"], 1) == 95.8
    assert round(100 * rows["NLB", "MAORIS (published)"]["recall"], 1) == 96.2
    assert round(100 * rows["NLB", "DuDe (published)"]["precision"], 1) == 88.9
    assert ("office_g", "MAORIS (published)") not in rows          # no full-size MAORIS output
    assert rows["office_g", "DuDe (published)"]["variant"] == "furnished" and rows["office_g", "DuDe (published)"]["fold"] == "B"


def test_markdown_sets_the_methods_beside_the_published_rows():
    rows = [dict(map=m, variant=v, method="voronoi", precision=p, recall=0.9, precision_area=p, recall_area=0.9)
            for m, p in (("NLB", 0.9), ("lab_a_scan", 0.8)) for v in ("plain", "furnished")]
    rows.append(dict(map="NLB", variant="plain", method="MAORIS (published)", precision=0.95, recall=0.96,
                     precision_area=0.95, recall_area=0.96))
    md = t1.markdown(rows, ["voronoi", "MAORIS (published)"], ["NLB", "lab_a_scan"], "cmd", 0)
    assert "| map | fold | voronoi plain P / R | voronoi furnished P / R | MAORIS (published) plain P / R |" in md
    assert "| NLB | A | 90.0 / 90.0 | 90.0 / 90.0 | 95.0 / 96.0 |" in md
    assert "| lab_a_scan | B | 80.0 / 90.0 | 80.0 / 90.0 | - |" in md
    assert "| **mean fold B** | 1 maps | **80.0 / 90.0** | **80.0 / 90.0** | - |" in md
    assert "Beside MAORIS (published) (plain maps it covers; mean P / R):" in md
    assert "| voronoi | **90.0 / 90.0** | **90.0 / 90.0** |" in md         # on NLB only: fold A and all
    assert "| MAORIS (published) | **95.0 / 96.0** | **95.0 / 96.0** |" in md


@pytest.mark.data
def test_table1_without_the_anchors_folder_says_so(ipa_maps_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(anchors, "anchors_dir", lambda: None)
    assert t1.main(["--maps", "lab_ipa", "--methods", "distance", "--out", str(tmp_path), "--no-progress"]) == 0
    assert "published segmentations not found" in capsys.readouterr().err
    rows = list(csv.DictReader(open(tmp_path / "table1_offline.csv")))
    assert {r["method"] for r in rows} == {"distance"}


@pytest.mark.data
def test_table1_on_robot_built_maps(ipa_maps_dir, tmp_path):
    assert t1.main(["--maps", "lab_ipa", "--methods", "distance", "--robot", "1", "--out", str(tmp_path),
                    "--no-progress"]) == 0
    md = (tmp_path / "table1_offline_robot1.md").read_text()
    assert "robot-built maps of level 1 (sim.robot_map, seed 0)" in md and "Beside MAORIS" not in md
    rows = list(csv.DictReader(open(tmp_path / "table1_offline_robot1.csv")))
    assert {r["method"] for r in rows} == {"distance"}               # no published rows on degraded maps
    clean = t1.map_data(ipa_maps_dir, "lab_ipa")
    robot = t1.map_data(ipa_maps_dir, "lab_ipa", robot=1)
    assert robot["gt"].shape == robot["plain"].shape == robot["furnished"].shape != clean["gt"].shape


@pytest.mark.data
def test_table1_active_runs_in_the_chosen_world(ipa_maps_dir, tmp_path, monkeypatch):
    import experiments._episodes as episodes
    seen = []

    class Stop(Exception):
        pass

    def fake_run(method, map_args, *args, **kw):
        seen.append([str(a) for a in map_args])
        raise Stop

    monkeypatch.setattr(episodes, "run_method", fake_run)
    with pytest.raises(Stop):
        t1.evaluate_active(ipa_maps_dir, ["lab_ipa"], 1, 0, tmp_path, False, robot=2, robot_seed=7,
                           frames="geometry", variants=("furnished",))
    assert seen[0][:2] == ["--map", f"{ipa_maps_dir / 'lab_ipa'}.png:robot=2:seed=7:frames=geometry"]
    assert "--furniture" in seen[0] and "--gt" in seen[0]
