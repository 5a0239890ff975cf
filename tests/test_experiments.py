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
    assert len(rows) == 2 * len(t1.METHODS)  # plain + furnished per method
    assert "Command: `python -m experiments.table1_segmentation --quick --maps lab_ipa" in md
    assert "Seed: 0" in md
    for r in rows:  # every CSV score appears in the Markdown table
        assert 0.0 <= float(r["precision"]) <= 1.0 and 0.0 <= float(r["recall"]) <= 1.0
        assert f"{100 * float(r['precision']):.1f} / {100 * float(r['recall']):.1f}" in md


def test_table1_refuses_unknown_maps(ipa_maps_dir, tmp_path, capsys):
    from experiments import table1_segmentation as t1
    assert t1.main(["--maps", "atlantis", "--out", str(tmp_path)]) == 2
    assert "atlantis" in capsys.readouterr().err
