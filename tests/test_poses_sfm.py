"""End to end: poses of a tiny textured room recovered with pycolmap, written and read back."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from clr3d_core.errors import Cancelled, OutputExistsError
from clr3d_core.eval.poses_bench import pose_errors
from clr3d_core.jobs import CancelToken
from clr3d_core.poses import PosesConfig, ensure_poses, estimate_poses
from clr3d_core.scene import load_scene
from clr3d_core.storage import write_png

from poses_scene import write_room

# one thread: COLMAP is seeded, and single-threaded mapping makes the run repeatable
CFG = PosesConfig(num_threads=1)


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def recovered(tmp_path_factory):
    root = tmp_path_factory.mktemp("poses") / "room"
    poses = write_room(root, n=16, size=64)
    # a featureless frame cannot register: it must be listed, not dropped silently
    write_png(root / "images" / "00016.png", np.full((64, 64, 3), 128, np.uint8))
    before = _digest(root / "images")
    res = estimate_poses(root, CFG)
    truth = {f"images/{i:05d}.png": c for i, c in enumerate(poses)}
    return root, res, truth, before


def test_registers_the_textured_views_and_lists_the_rest(recovered):
    root, res, truth, _ = recovered
    assert res.total == 17
    assert res.registered >= 15
    assert "images/00016.png" in res.unregistered
    assert set(res.unregistered) | {f.name for f in res.frames} == set(truth) | {
        "images/00016.png"}
    d = res.to_dict()
    for key in ("registered", "total", "seconds", "reprojection_error_px", "scale_source"):
        assert key in d
    assert d["scale_source"] == "depth" and d["metric"]
    assert 0 < d["reprojection_error_px"] < 2.0
    assert json.loads(json.dumps(d)) == d


def test_recovered_poses_match_the_truth_metric_and_z_up(recovered):
    _, res, truth, _ = recovered
    err = pose_errors({f.name: f.c2w for f in res.frames}, truth)
    assert err["compared"] == res.registered
    assert err["position_err_median_m"] < 0.15
    assert err["rotation_err_median_deg"] < 5.0
    # metric scale from depth and gravity alignment on their own (the Sim(3) only fixes yaw
    # and the origin): scale near 1, z axes agree
    assert err["sim3_scale"] == pytest.approx(1.0, abs=0.08)
    assert err["gravity_tilt_deg"] < 4.0
    heights = [f.c2w[2, 3] for f in res.frames]
    spread = max(heights) - min(heights)
    assert spread < 0.2  # all cameras stood at 1.2 m
    if res.floor_found:
        assert np.median(heights) == pytest.approx(1.2, abs=0.15)


def test_outputs_load_back_and_images_are_untouched(recovered):
    from clr3d_core.scene.colmap import read_colmap

    root, res, _, before = recovered
    assert _digest(root / "images") == before
    scene = load_scene(root)
    assert scene.layout == "transforms" and scene.metric and scene.has_poses
    assert [f.name for f in scene.frames] == [f.name for f in res.frames]
    for a, b in zip(scene.frames, res.frames):
        np.testing.assert_allclose(a.c2w, b.c2w, atol=1e-6)
        assert a.depth_path is not None and a.depth_path.name == Path(a.name).with_suffix(
            ".png").name
    model = read_colmap(root / "sparse" / "0", root / "images", root)
    assert [f.name for f in model.frames] == [f.name for f in res.frames]
    for a, b in zip(model.frames, res.frames):
        np.testing.assert_allclose(a.c2w, b.c2w, atol=1e-4)
    report = json.loads((root / ".clr3d" / "poses" / "report.json").read_text())
    assert report["registered"] == res.registered


def test_existing_poses_are_not_overwritten(recovered):
    root, _, _, _ = recovered
    stamp = (root / "transforms.json").stat().st_mtime_ns
    with pytest.raises(OutputExistsError, match="--force"):
        estimate_poses(root, CFG)
    assert ensure_poses(root, CFG) is None  # posed now: nothing to do
    assert (root / "transforms.json").stat().st_mtime_ns == stamp


def test_cancel_writes_nothing(tmp_path):
    root = tmp_path / "room"
    write_room(root, n=6, size=48, depth=False)
    token = CancelToken()
    token.cancel()
    with pytest.raises(Cancelled):
        estimate_poses(root, CFG, cancel=token)
    assert not (root / "transforms.json").exists() and not (root / "sparse").exists()


def test_cli_poses_json_without_depth(tmp_path, capsys):
    from clr3d_core.cli.main import main

    root = tmp_path / "room"
    write_room(root, n=16, size=64, depth=False)
    assert main(["poses", str(root), "--json", "--matcher", "sequential", "--threads", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["registered"] >= 15 and out["total"] == 16
    assert out["scale_source"] == "none" and out["matcher"] == "sequential"
    from clr3d_core.cli.cmd_poses import describe

    text = describe(out)
    assert f"registered {out['registered']} of 16 images" in text and "scale from none" in text
    assert (root / "transforms.json").is_file() and not (root / "scene.json").exists()
    assert not load_scene(root).metric
    assert main(["poses", str(root)]) == 2
    assert "--force" in capsys.readouterr().err


def test_bench_poses_on_a_posed_scene(tmp_path, capsys):
    from clr3d_core.cli.main import main

    root = tmp_path / "posed"
    write_room(root, n=16, size=64, posed=True)
    before = sorted(p.name for p in root.iterdir())
    assert main(["bench", "poses", str(root), "--json", "--threads", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["benchmark"] == "poses" and out["total"] == 16
    assert out["registered_fraction"] >= 0.9
    assert out["position_err_median_m"] < 0.15 and out["rotation_err_median_deg"] < 5.0
    assert out["scale_source"] == "depth" and not out["intrinsics_refined"]
    from clr3d_core.eval.poses_bench import describe

    assert "median position error" in describe(out)
    assert "n/a" in describe({**out, "position_err_median_m": None})
    assert sorted(p.name for p in root.iterdir()) == before  # the original is only read


def test_folder_settings_are_respected_when_writing(tmp_path):
    """A scene.json saying y-up and another unit: the written poses load back as the world
    the job returned; its stated intrinsics are kept fixed."""
    from clr3d_core.storage import write_json

    root = tmp_path / "room"
    write_room(root, n=16, size=64)
    write_json(root / "scene.json", {"up_axis": "y", "metric_scale": 2.0,
                                     "intrinsics": {"fx": 32.0, "fy": 32.0}})
    res = estimate_poses(root, CFG)
    assert not res.intrinsics_refined and res.frames[0].intrinsics.fx == 32.0
    assert res.registered >= 15 and any("up_axis y" in n for n in res.notes)
    scene = load_scene(root)
    assert scene.metric
    for a, b in zip(scene.frames, res.frames):
        np.testing.assert_allclose(a.c2w, b.c2w, atol=1e-6)
    heights = [f.c2w[2, 3] for f in res.frames]
    assert max(heights) - min(heights) < 0.2


def test_depth_links_out_of_the_folder_are_refused(tmp_path):
    from clr3d_core.errors import SceneError

    root = tmp_path / "room"
    write_room(root, n=4, size=32, depth=False)
    outside = tmp_path / "elsewhere.png"
    write_png(outside, np.zeros((32, 32), np.uint16))
    (root / "depth").mkdir()
    (root / "depth" / "00000.png").symlink_to(outside)
    with pytest.raises(SceneError, match="outside the scene folder"):
        estimate_poses(root, CFG)
    assert not (root / ".clr3d").exists()


def test_featureless_images_give_a_clear_error(tmp_path):
    from clr3d_core.errors import SceneError

    root = tmp_path / "blank"
    for i in range(4):
        write_png(root / "images" / f"{i:05d}.png", np.full((32, 32, 3), 90 + i, np.uint8))
    with pytest.raises(SceneError, match="no model: only 0 of 4 images"):
        estimate_poses(root, CFG)
    assert not (root / "transforms.json").exists()
