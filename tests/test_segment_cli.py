"""`clr3d segment` and `clr3d bench segment` on a tiny generated room."""

import json

import numpy as np
import pytest

from clr3d_core.cli import main as cli
from clr3d_core.scene import load_scene


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("seg") / "scene"
    rc = cli.main(["generate", str(out), "--level", "single-room", "--seed", "5", "--views", "6",
                   "--size", "32x24", "--no-questions"])
    assert rc == 0
    return out


def _run(capsys, *args):
    rc = cli.main(list(args))
    captured = capsys.readouterr()
    return rc, captured.out


def test_segment_mesh_labels_prints_tables_and_writes_the_picture(scene_dir, capsys):
    gt = load_scene(scene_dir).ground_truth
    rc, out = _run(capsys, "segment", str(scene_dir), "--labels", "mesh", "--voxel", "0.06",
                   "--json")
    assert rc == 0
    r = json.loads(out)
    assert len(r["rooms"]) == len(gt.rooms) == 1
    labels = {o.label for o in gt.objects}
    assert {i["label"] for i in r["instances"]} <= labels
    # nearly every ground-truth object is found once (perfect voxels)
    assert abs(len(r["instances"]) - len(gt.objects)) <= max(2, len(gt.objects) // 5)
    assert all(0 <= i["room"] < len(r["rooms"]) for i in r["instances"])
    assert sorted(k for room in r["rooms"] for k in room["instance_ids"]) == \
        [i["id"] for i in r["instances"]]
    png = scene_dir / ".clr3d" / "segment" / "floorplan.png"
    from PIL import Image

    img = np.asarray(Image.open(png))
    assert img.ndim == 3 and min(img.shape[:2]) > 100
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > len(gt.rooms)
    with np.load(scene_dir / ".clr3d" / "segment" / "instances.npz", allow_pickle=False) as z:
        assert z["points"].shape == (r["voxels"], 3)
        assert set(np.unique(z["instance"])) - {-1} == {i["id"] for i in r["instances"]}
    # results are not overwritten unless asked
    rc, _ = _run(capsys, "segment", str(scene_dir), "--labels", "mesh", "--voxel", "0.06")
    assert rc == 2
    rc, text = _run(capsys, "segment", str(scene_dir), "--labels", "mesh", "--method", "dbscan",
                    "--voxel", "0.06", "--force")
    assert rc == 0 and "dbscan method" in text and "room" in text


@pytest.mark.slow
def test_segment_field_labels_from_a_depth_initialised_field(scene_dir, capsys):
    rc, out = _run(capsys, "segment", str(scene_dir), "--labels", "field", "--iterations", "0",
                   "--field-voxel", "0.08", "--features", "semantic", "--force", "--json")
    assert rc == 0
    r = json.loads(out)
    assert r["labels"] == "field" and r["features"] == "semantic" and r["voxels"] > 1000
    assert (scene_dir / ".clr3d" / "field" / "field.npz").is_file()
    assert r["instances"] and isinstance(r["rooms"], list)
    # the fused labels are kept beside the field and reused while the checkpoint is unchanged
    rc, out = _run(capsys, "segment", str(scene_dir), "--labels", "field", "--features",
                   "semantic", "--force", "--json")
    again = json.loads(out)
    assert rc == 0 and any("reused the fused labels" in n for n in again["notes"])
    assert again["instances"] == r["instances"]


@pytest.mark.slow
def test_segment_defaults_to_the_lseg_labels_and_needs_no_masks(scene_dir, tmp_path, capsys):
    # a copy of the scene without its semantic masks: what a user's own capture looks like
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(scene_dir, bare, ignore=shutil.ignore_patterns(".clr3d"))
    shutil.rmtree(bare / "semantic")
    (bare / "semantic.json").unlink()
    meta = json.loads((bare / "transforms.json").read_text())
    for frame in meta["frames"]:
        del frame["semantic_file_path"]
    (bare / "transforms.json").write_text(json.dumps(meta))
    rc, out = _run(capsys, "segment", str(bare), "--iterations", "0", "--field-voxel", "0.08")
    assert rc == 0 and "voxels from field with lseg labels" in out
    r = json.loads((bare / ".clr3d" / "segment" / "segmentation.json").read_text())
    assert r["features"] == "lseg" and r["voxels"] > 1000
    # the oracle needs the masks: a clear error naming what is missing, not a result
    rc = cli.main(["segment", str(bare), "--features", "semantic", "--force", "--json"])
    err = capsys.readouterr().err
    assert rc == 2 and "semantic" in err and "Traceback" not in err


def test_bench_segment_on_a_one_scene_dataset(scene_dir, tmp_path, capsys):
    ds = tmp_path / "ds"
    (ds / "scenes").mkdir(parents=True)
    (ds / "scenes" / "s0").symlink_to(scene_dir, target_is_directory=True)
    (ds / "splits.json").write_text(json.dumps({"train": ["s0"], "val": [], "test": ["s0"]}))
    prior = tmp_path / "prior.json"
    rc, out = _run(capsys, "bench", "segment", str(ds), "--labels", "mesh", "--compare",
                   "--voxel", "0.06", "--save-prior", str(prior), "--json")
    assert rc == 0
    r = json.loads(out)
    for key in ("count_acc", "count_acc_touching", "ap50", "room_count_acc", "room_miou"):
        assert key in r
    assert r["room_count_acc_all"] == 1.0 and r["room_miou"] > 0.8
    assert r["count_acc"] >= r["other_method"]["count_acc"]
    assert r["ap50"] > 0.5
    learnt = json.loads(prior.read_text())
    assert r["prior"] == "1 training scenes" and learnt["smallest"]
    rc, out = _run(capsys, "segment", str(scene_dir), "--labels", "mesh", "--voxel", "0.06",
                   "--prior", str(prior), "--force", "--json")
    assert rc == 0 and json.loads(out)["prior"] == "1 training scenes"
    (ds / "splits.json").write_text(json.dumps({"test": ["../../elsewhere"]}))
    rc, _ = _run(capsys, "bench", "segment", str(ds), "--labels", "mesh")
    assert rc == 2
