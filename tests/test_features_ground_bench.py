"""``clr3d bench ground`` on a tiny generated dataset with semantic features (2-step fields)."""

from __future__ import annotations

import json

import pytest

from clr3d_core.cli.main import main

from features_text_model import shared_text_encoder


@pytest.mark.slow
def test_bench_ground_reports_the_figures(tmp_path, monkeypatch, capsys):
    from clr3d_core.features import text

    monkeypatch.setattr(text, "_DEFAULT", shared_text_encoder())
    data = tmp_path / "data"
    assert main(["dataset", str(data), "--scenes", "3", "--level", "single-room", "--seed",
                 "700", "--views", "8", "--size", "48x40", "--no-questions"]) == 0
    capsys.readouterr()
    assert main(["bench", "ground", str(data), "--features", "semantic", "--iterations", "2",
                 "--json"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("miou_2d", "miou_3d", "synonym_top1", "synonym_top1_swap", "ms_per_concept",
                "per_category_3d"):
        assert key in r
    assert r["scenes"] == 1 and r["synonym_pairs"] >= 1
    # ground-truth features: walls, floor and ceiling are found in 3D almost perfectly
    assert r["per_category_3d"]["wall"] > 0.8 and r["per_category_3d"]["floor"] > 0.8
    assert r["miou_2d"] > 0.5 and r["miou_3d"] > 0.5
    assert main(["bench", "ground", str(data), "--split", "val", "--every", "0"]) == 2
