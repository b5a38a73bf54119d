"""``clr3d bench ground`` on a tiny generated dataset with semantic features (2-step fields),
and its seen-surface truth on a hand-made camera and planes."""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

from clr3d_core.cli.main import main
from clr3d_core.eval.ground_bench import _nearest_labels, _seen_surface
from clr3d_core.scene.structures import Frame, Intrinsics

from features_text_model import shared_text_encoder


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    """A 3-scene single-room dataset (8 views of 48x40) without fields; tests copy it."""
    data = tmp_path_factory.mktemp("ground_bench") / "data"
    assert main(["dataset", str(data), "--scenes", "3", "--level", "single-room", "--seed",
                 "700", "--views", "8", "--size", "48x40", "--no-questions"]) == 0
    return data


@pytest.fixture
def dataset(tiny_dataset, tmp_path, monkeypatch, capsys):
    from clr3d_core.features import text

    monkeypatch.setattr(text, "_DEFAULT", shared_text_encoder())
    capsys.readouterr()
    copy = tmp_path / "data"
    shutil.copytree(tiny_dataset, copy, symlinks=True)
    return copy


def _bench(capsys, *args) -> dict:
    assert main(["bench", "ground", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.slow
def test_bench_ground_reports_the_figures(dataset, capsys):
    r = _bench(capsys, dataset, "--features", "semantic", "--iterations", "2")
    for key in ("miou_2d", "miou_3d", "synonym_top1", "synonym_top1_swap", "ms_per_concept",
                "per_category_3d", "per_scene", "peak_rss_mb"):
        assert key in r
    assert r["scenes"] == 1 and r["synonym_pairs"] >= 1
    # ground-truth features: walls, floor and ceiling are found in 3D almost perfectly
    assert r["per_category_3d"]["wall"] > 0.8 and r["per_category_3d"]["floor"] > 0.8
    assert r["miou_2d"] > 0.5 and r["miou_3d"] > 0.5
    assert r["preset"] == "fast" and [s["voxel_m"] for s in r["per_scene"]] == [0.04]
    # the truth from seen surfaces only: most voxels are next to a surface some frame saw
    assert 0.5 < r["miou_3d_seen"] <= 1.0 and 0.0 <= r["unseen_truth_share_3d"] < 0.5
    assert r["per_category_3d_seen"]["floor"] > 0.8
    assert main(["bench", "ground", str(dataset), "--split", "val", "--every", "0"]) == 2
    assert main(["bench", "ground", str(dataset), "--threads", "0"]) == 2


@pytest.mark.slow
def test_bench_ground_preset_sets_the_voxel_of_new_fields_only(dataset, capsys):
    r = _bench(capsys, dataset, "--features", "semantic", "--preset", "quality",
               "--iterations", "2")
    (scene,) = r["per_scene"]
    assert r["preset"] == "quality" and scene["voxel_m"] == pytest.approx(0.025)
    assert scene["field"].startswith("fitted") and scene["field_seconds"] >= 0
    assert scene["labelled_voxels"] > 0 and r["miou_3d"] > 0.5
    # a scene that has a field keeps it, whatever preset is asked for
    again = _bench(capsys, dataset, "--features", "semantic", "--preset", "fast",
                   "--iterations", "2")
    (scene2,) = again["per_scene"]
    assert scene2["voxel_m"] == pytest.approx(0.025) and scene2["field"].startswith("reused")
    assert again["miou_3d"] == pytest.approx(r["miou_3d"])


def _plane(z: float, half: float, voxel: float) -> np.ndarray:
    """(n, 3) lattice points of the square |x|, |y| <= half at height z."""
    r = np.arange(-half, half + voxel / 2, voxel)
    x, y = np.meshgrid(r, r, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], 1)


def test_seen_surface_marks_what_the_depth_saw(tmp_path):
    # one camera at the origin looking along +z (OpenCV), 32x32 px, focal 16: at z = 1 m it sees
    # the square |x|, |y| <= 1 m; its depth map is the plane z = 1 m everywhere
    np.save(tmp_path / "d.npy", np.ones((32, 32), np.float32))
    frame = Frame(0, "f", tmp_path / "f.png", Intrinsics(16.0, 16.0, 15.5, 15.5, 32, 32),
                  c2w=np.eye(4), depth_path=tmp_path / "d.npy")
    voxel = 0.1
    near, far = _plane(1.0, 2.0, voxel), _plane(2.0, 2.0, voxel)  # far: hidden behind
    seen = _seen_surface(SimpleNamespace(frames=(frame,)), np.concatenate([near, far]), voxel)
    seen_near, seen_far = seen[:len(near)], seen[len(near):]
    inside = np.abs(near[:, :2]).max(1) <= 0.9
    outside = np.abs(near[:, :2]).max(1) >= 1.1
    assert seen_near[inside].all() and not seen_near[outside].any()
    assert not seen_far.any()
    # no frame with depth: no seen set at all
    blind = Frame(0, "f", tmp_path / "f.png", frame.intrinsics, c2w=np.eye(4))
    assert _seen_surface(SimpleNamespace(frames=(blind,)), near, voxel) is None


def test_nearest_labels_stop_at_one_and_a_half_voxels():
    gt = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    pts = np.array([[0.1, 0.0, 0.0], [0.9, 0.0, 0.0], [0.5, 0.5, 0.5]])
    labels, near = _nearest_labels(gt, np.array([3, 7]), pts, voxel=0.1)
    assert labels.tolist() == [3, 7, -1] and near[:2].tolist() == [0, 1]
    empty, _ = _nearest_labels(np.zeros((0, 3)), np.zeros(0, np.int64), pts, voxel=0.1)
    assert empty.tolist() == [-1, -1, -1]


@pytest.mark.slow
def test_bench_ground_scores_several_datasets_as_one_set_of_scenes(dataset, tmp_path, capsys):
    one = _bench(capsys, dataset, "--features", "semantic", "--iterations", "2")
    twin = tmp_path / "twin"
    shutil.copytree(dataset, twin, symlinks=True)
    both = _bench(capsys, dataset, twin, "--features", "semantic", "--iterations", "2")
    assert both["scenes"] == 2 * one["scenes"]
    assert [s["dataset"] for s in both["per_scene"]] == [str(dataset), str(twin)]
    # the same scene twice: every confusion doubles, so every IoU stays what it was
    assert both["miou_3d"] == pytest.approx(one["miou_3d"])
    assert both["miou_2d"] == pytest.approx(one["miou_2d"])
    assert both["synonym_pairs"] == 2 * one["synonym_pairs"]
    assert main(["bench", "ground", str(dataset), str(tmp_path / "none")]) == 2
    assert "splits.json" in capsys.readouterr().err
