"""``clr3d ground`` on a tiny generated room with semantic features (2-step field)."""

from __future__ import annotations

import json

import pytest

from clr3d_core.cli.main import main

from features_text_model import shared_text_encoder


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    out = tmp_path_factory.mktemp("ground") / "room"
    assert main(["generate", str(out), "--level", "single-room", "--seed", "1", "--views", "8",
                 "--size", "40x32", "--no-questions"]) == 0
    return out


@pytest.mark.slow
def test_ground_counts_voxels_renders_and_reuses(room, tmp_path, monkeypatch, capsys):
    from clr3d_core.features import text

    monkeypatch.setattr(text, "_DEFAULT", shared_text_encoder())
    capsys.readouterr()
    labels = set(json.loads((room / "semantic.json").read_text()).values())
    assert "refrigerator" in labels and "sofa" not in labels
    png = tmp_path / "fridge.png"
    args = ["ground", str(room), "fridge", "--features", "semantic", "--iterations", "2",
            "--out", str(png), "--json"]
    assert main(args) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["concept"] == "fridge" and r["voxels"] > 0 and r["threshold"] == 0.5
    assert r["names"] == "refrigerator"
    assert 0 < r["voxels"] < r["voxels_total"] and png.is_file()
    assert (room / ".clr3d" / "features" / "semantic.npz").is_file()
    assert main(args) == 2                                   # the heatmap exists: refused
    capsys.readouterr()
    assert main(["ground", str(room), "couch", "--features", "semantic", "--json"]) == 0
    r2 = json.loads(capsys.readouterr().out)
    assert r2["voxels"] == 0                                 # no sofa in this kitchen
    assert any("reused the feature grid" in n for n in r2["notes"])
    assert main(["ground", str(room), "kitten", "--features", "semantic"]) == 0
    assert "names no label of the vocabulary" in capsys.readouterr().out
    assert main(["ground", str(room), "fridge", "--frame", "99"]) == 2
