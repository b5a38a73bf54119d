"""Fitting the field on a tiny ray-cast box room: fit, render, checkpoint, resume, cancel."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import Cancelled, InputError, SceneError
from clr3d_core.field import (FieldConfig, extract_mesh, fit, load_checkpoint, preset,
                              render_camera, save_checkpoint, split_frames)
from clr3d_core.field.evaluate import psnr
from clr3d_core.jobs import CancelToken
from field_scene import make_frames, one_torch_thread

TINY = FieldConfig(voxel_size=0.06, iterations=2, rays_per_step=256, checkpoint_every=1000)


@pytest.fixture(scope="module", autouse=True)
def _threads():
    with one_torch_thread():
        yield


@pytest.fixture(scope="module")
def room():
    return make_frames(size=48)


@pytest.fixture(scope="module")
def fitted(room):
    data, _, _ = room
    cfg = TINY.replace(iterations=80, rays_per_step=2048)
    return fit(data, cfg, split_frames(data, 8))


def test_box_room_fits_and_renders_back(room, fitted):
    data, _, _ = room
    m = fitted.metrics
    assert fitted.mode == "depth-guided"
    assert fitted.split.heldout == (7, 15, 23)
    assert m["psnr_train_last"] > 28.0
    assert m["psnr_heldout"] > 23.0
    assert m["depth_err_median_m"] < 0.03
    # a training view renders back close to its image, with the right depth, fully opaque
    i = 0
    out = render_camera(fitted.field, data.K[i], data.c2w[i], 48, 48, fitted.config)
    assert psnr(out.rgb, data.images[i] / 255.0) > 26.0
    assert np.median(np.abs(out.depth - data.depth[i])) < 0.03
    assert out.acc.mean() > 0.97
    # guided (ray-cast iso-surface + band) and whole-ray marching agree
    marched = render_camera(fitted.field, data.K[i], data.c2w[i], 48, 48, fitted.config,
                            guided=False)
    assert np.median(np.abs(marched.depth - out.depth)) < 0.02
    assert psnr(marched.rgb, out.rgb) > 25.0


def test_mesh_lies_on_the_room_surfaces(room, fitted):
    import open3d as o3d

    _, _, box_room = room
    mesh = extract_mesh(fitted.field)
    assert len(mesh.faces) > 1000
    assert mesh.colors.shape == (len(mesh.vertices), 3)
    gt = o3d.t.geometry.RaycastingScene()
    v, f = box_room.mesh()
    gt.add_triangles(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32)))
    dist = gt.compute_distance(o3d.core.Tensor(mesh.vertices.astype(np.float32))).numpy()
    assert np.median(dist) < 0.03


def test_two_iteration_smoke_fit_both_paths(room):
    data, _, _ = room
    small = data.subset(range(8))
    res = fit(small, TINY, split_frames(small, 0), evaluate=False)
    assert res.steps == 2 and res.mode == "depth-guided"
    res = fit(small, TINY.replace(coarse_levels=1, upsample_at=(1,), far=3.0), rgb_only=True,
              split=split_frames(small, 4))
    assert res.mode == "rgb-only" and res.steps == 2
    assert res.field.geometry.voxel_size == pytest.approx(0.06)
    assert res.metrics["depth_err_median_m"] is not None  # depth still scores the rgb-only fit
    assert np.isfinite(res.field.density.detach().numpy()).all()


def test_checkpoint_round_trip(tmp_path, fitted):
    path = tmp_path / "field.npz"
    cfg = fitted.config.replace(colour_mode="mlp")
    from clr3d_core.field.model import make_field

    mlp_field = make_field(fitted.field.geometry, cfg)
    for fld, c in ((fitted.field, fitted.config), (mlp_field, cfg)):
        save_checkpoint(path, fld, c, 7, "depth-guided", 1.5)
        back, info = load_checkpoint(path)
        assert info.step == 7 and info.mode == "depth-guided" and info.config == c
        assert info.geometry == fld.geometry
        for a, b in zip(fld.state_dict().values(), back.state_dict().values()):
            assert torch.equal(a, b)
    with np.load(path, allow_pickle=False) as z:  # plain arrays only
        assert "meta" in z.files and z["density"].dtype == np.float32


def test_checkpoint_refuses_other_files(tmp_path):
    with pytest.raises(SceneError, match="no field checkpoint"):
        load_checkpoint(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, meta=np.frombuffer(b'{"format": "clr3d-field", "version": 99}', np.uint8))
    with pytest.raises(SceneError, match="version 99"):
        load_checkpoint(bad)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(SceneError, match="junk.npz"):
        load_checkpoint(tmp_path / "junk.npz")


def test_resume_and_cancel_keep_the_last_good_checkpoint(tmp_path, room):
    data, _, _ = room
    small = data.subset(range(8))
    split = split_frames(small, 0)
    ckpt = tmp_path / "field.npz"
    cfg = TINY.replace(iterations=6, checkpoint_every=2)
    token = CancelToken()

    def progress(done, total, message=""):
        if done == 3:
            token.cancel()

    with pytest.raises(Cancelled):
        fit(small, cfg, split, progress=progress, cancel=token, checkpoint=ckpt)
    _, info = load_checkpoint(ckpt)
    assert info.step == 2  # the checkpoint of step 2 survives; step 3 never got saved
    steps_seen = []
    res = fit(small, cfg, split, progress=lambda d, t, m="": steps_seen.append(d),
              checkpoint=ckpt, evaluate=False)
    assert res.resumed_from == 2 and res.steps == 6
    assert steps_seen[0] == 3 and steps_seen[-1] == 6
    assert load_checkpoint(ckpt)[1].step == 6
    # a finished checkpoint resumes to no work at all
    again = fit(small, cfg, split, checkpoint=ckpt, evaluate=False)
    assert again.resumed_from == 6 and again.steps == 6
    with pytest.raises(InputError, match="rgb-only"):
        fit(small, cfg, split, checkpoint=ckpt, rgb_only=True, evaluate=False)


def test_presets_and_config_validation():
    assert preset("fast").voxel_size > 0
    assert preset("fast", rgb_only=True).coarse_levels == 1
    with pytest.raises(InputError, match="unknown preset"):
        preset("nope")
    with pytest.raises(InputError, match="upsample_at"):
        FieldConfig(coarse_levels=1)
    with pytest.raises(InputError, match="holdout"):
        split_frames(make_frames(size=32, n_points=1, yaws=4)[0], 1)


def test_split_holds_out_frames_and_capture_points(room):
    data = room[0]  # 2 capture points x 12 yaws
    s = split_frames(data, 8)
    assert s.heldout == (7, 15, 23) and s.novel == () and len(s.train) == 21
    s = split_frames(data, 8, novel_every=2)  # point 1 = frames 12..23 held out whole
    assert s.novel == tuple(range(12, 24)) and s.heldout == (7,)
    assert not set(s.train) & set(range(12, 24)) and 7 not in s.train
    with pytest.raises(InputError, match="novel"):
        split_frames(data, 8, novel_every=1)
