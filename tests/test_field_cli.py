"""``clr3d fit`` and ``clr3d bench fit`` on a tiny generated room (2 optimisation steps)."""

import json

import pytest
import torch

from clr3d_core.cli.main import main
from field_scene import one_torch_thread


@pytest.fixture(scope="module", autouse=True)
def _threads():
    with one_torch_thread():
        yield


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("fitcli") / "room"
    assert main(["generate", str(out), "--level", "single-room", "--seed", "1", "--views", "16",
                 "--size", "40x32"]) == 0
    return out


def _json(capsys):
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_fit_writes_a_resumable_checkpoint(scene, capsys):
    assert main(["fit", str(scene), "--iterations", "2", "--holdout", "4", "--threads", "1",
                 "--voxel", "0.12", "--json"]) == 0
    r = _json(capsys)
    for key in ("seconds", "psnr_heldout", "depth_err_median_m", "grid_shape", "peak_rss_mb",
                "psnr_novel", "depth_err_novel_m"):
        assert key in r
    assert r["mode"] == "depth-guided" and r["steps"] == 2 and r["resumed_from"] is None
    assert r["n_heldout"] == 4 and len(r["grid_shape"]) == 3 and r["psnr_heldout"] > 10
    ckpt = scene / ".clr3d" / "field" / "field.npz"
    assert ckpt.is_file() and (ckpt.parent / "metrics.json").is_file()
    # a second run resumes from step 2 instead of overwriting
    assert main(["fit", str(scene), "--iterations", "3", "--holdout", "4", "--voxel", "0.12",
                 "--json"]) == 0
    assert _json(capsys)["resumed_from"] == 2
    # another mode needs --restart
    assert main(["fit", str(scene), "--rgb-only", "--iterations", "2", "--voxel", "0.12",
                 "--json"]) == 2
    assert "--restart" in capsys.readouterr().err
    assert main(["fit", str(scene), "--rgb-only", "--iterations", "2", "--holdout", "4",
                 "--voxel", "0.12", "--restart", "--json"]) == 0
    r = _json(capsys)
    assert r["mode"] == "rgb-only" and r["resumed_from"] is None


def test_fit_refuses_bad_input(tmp_path, scene, capsys):
    assert main(["fit", str(tmp_path / "missing")]) == 2
    assert main(["fit", str(scene), "--holdout", "1"]) == 2
    assert "holdout" in capsys.readouterr().err
    if not torch.cuda.is_available():
        assert main(["fit", str(scene), "--device", "cuda", "--iterations", "1"]) == 2
        assert "no CUDA GPU" in capsys.readouterr().err


def test_bench_fit_reports_field_and_tsdf(scene, capsys, tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "fit", str(scene), "--iterations", "2", "--holdout", "4", "--json",
                 "--voxel", "0.12", "--chamfer-samples", "5000", "--out", str(out)]) == 0
    r = _json(capsys)
    assert r["benchmark"] == "fit"
    for side in ("field", "tsdf"):
        for key in ("seconds", "psnr_heldout", "depth_err_median_m", "chamfer_m"):
            assert r[side][key] is not None, (side, key)
    assert set(r["ratios"]) >= {"seconds_field_over_tsdf", "psnr_heldout_gain_db",
                                "chamfer_field_over_tsdf"}
    assert json.loads(out.read_text())["field"]["steps"] == 2
    assert main(["bench", "fit", str(scene), "--out", str(out)]) == 2  # never overwrites


def test_bench_fuse_reports_time_and_memory(scene, capsys):
    assert main(["bench", "fuse", str(scene), "--dim", "16", "--map-size", "8", "--threads", "1",
                 "--json"]) == 0
    r = _json(capsys)
    assert r["benchmark"] == "fuse" and r["dim"] == 16 and r["frames"] == 16
    assert 0 < r["fused_voxels"] <= r["occupied_voxels"]
    assert r["seconds"] >= 0 and r["peak_rss_mb"] > 0
    assert main(["bench", "fuse", str(scene), "--dim", "0"]) == 2
