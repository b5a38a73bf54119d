"""Coarse-to-fine and empty-space skipping: upsampling keeps the rendering, cropping keeps the
nodes, the occupancy test never skips a sample with an occupied corner, devices are checked."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import InputError
from clr3d_core.field import FieldConfig, GridGeometry, fit, split_frames
from clr3d_core.field.fit import _crop
from clr3d_core.field.grid import corners, lookup
from clr3d_core.field.model import make_field, set_density_from_sigma
from clr3d_core.field.render import render_march
from field_scene import make_frames, one_torch_thread

GEOM = GridGeometry((0.0, 0.0, 0.0), 0.2, (11, 9, 7))  # 2 x 1.6 x 1.2 m


def _smooth_field(cfg=FieldConfig(voxel_size=0.1)):
    """A field with a smooth density bump and smooth colours."""
    field = make_field(GEOM, cfg)
    p = GEOM.node_points()
    sigma = 0.05 + 0.6 * np.exp(-np.sum((p - [1.0, 0.8, 0.6]) ** 2, 1) / 0.3)
    set_density_from_sigma(field, sigma)
    with torch.no_grad():
        field.colour[:] = torch.tensor(np.sin(3 * p), dtype=torch.float32)
    return field


def _rays(n=200, seed=0):
    g = torch.Generator().manual_seed(seed)
    o = torch.tensor([0.05, 0.05, 0.05]) + 0.1 * torch.rand(n, 3, generator=g)
    d = torch.nn.functional.normalize(torch.rand(n, 3, generator=g) + 0.3, dim=1)
    return o, d


def _render(field, o, d):
    with torch.no_grad():
        return render_march(field, o, d, 0.5 * field.geometry.voxel_size, 0.0, 5.0,
                            fast_alpha_threshold=0.0)


def test_upsampling_keeps_the_density_per_metre_and_the_rendering():
    field = _smooth_field()
    o, d = _rays()
    before = _render(field, o, d)
    assert 0.2 < float(before.acc.mean()) < 0.9  # neither empty nor saturated: a sensitive test
    field.upsample()
    after = _render(field, o, d)
    assert field.geometry.voxel_size == pytest.approx(0.1)
    np.testing.assert_allclose(after.acc, before.acc, atol=0.03)
    np.testing.assert_allclose(after.rgb, before.rgb, atol=0.03)
    # onto a cropped finer grid (regrid) the same holds
    field2 = _smooth_field()
    field2.regrid(GridGeometry((0.0, 0.0, 0.0), 0.1, (21, 17, 13)))
    np.testing.assert_allclose(_render(field2, o, d).acc, before.acc, atol=0.03)


def test_crop_keeps_old_nodes_exactly_and_shrinks_to_the_dense_box():
    cfg = FieldConfig(voxel_size=0.2, shrink_threshold=1e-3, bounds_margin=0.0)
    field = make_field(GEOM, cfg)
    p = GEOM.node_points()
    dense = (np.abs(p - [1.0, 0.8, 0.6]) <= [0.45, 0.25, 0.25]).all(1)
    set_density_from_sigma(field, np.where(dense, 2.0, 1e-6))
    old = field.density.detach().clone()
    assert _crop(field, cfg, 0.2)
    new = field.geometry
    assert new.voxel_size == pytest.approx(0.2)
    assert all(a < b for a, b in zip(new.shape, GEOM.shape))
    # every new node is an old node and carries its value
    pts = torch.tensor(new.node_points(), dtype=torch.float32)
    expected = lookup(old, corners(GEOM, pts))
    torch.testing.assert_close(field.density.detach(), expected, atol=1e-5, rtol=1e-5)
    assert (np.asarray(new.origin) / 0.2 - np.round(np.asarray(new.origin) / 0.2)
            == pytest.approx(0.0, abs=1e-6))
    # nothing dense: no crop
    empty = make_field(GEOM, cfg)
    set_density_from_sigma(empty, np.full(GEOM.n_nodes, 1e-6))
    assert not _crop(empty, cfg, 0.2) and empty.geometry == GEOM


def test_occupancy_test_never_skips_a_sample_with_a_corner_above_the_threshold():
    field = make_field(GEOM, FieldConfig(voxel_size=0.2))
    rng = np.random.default_rng(3)
    set_density_from_sigma(field, np.where(rng.random(GEOM.n_nodes) < 0.05, 1.0, 1e-6))
    field.update_occupancy(1e-2)
    assert float(field.occupancy.float().mean()) < 0.8  # some space is skipped at all
    pts = torch.tensor(rng.uniform(GEOM.bounds[0], GEOM.bounds[1], (5000, 3)),
                       dtype=torch.float32)
    c = corners(GEOM, pts)
    dense_corner = (field.density.detach()[c.rows, 0] > -5.0).any(1)
    kept = field.occupied_at(pts)
    assert bool(dense_corner.any()) and bool((~kept).any())
    assert bool(kept[dense_corner].all())


def test_rgb_only_fit_crops_then_upsamples(tmp_path):
    with one_torch_thread():
        data = make_frames(size=32, n_points=1, yaws=8)[0]
        cfg = FieldConfig(voxel_size=0.1, coarse_levels=1, upsample_at=(30,), shrink_at=(20,),
                          iterations=32, rays_per_step=1024, alpha_init=1e-4,
                          fast_alpha_threshold=1e-7, occupancy_threshold=1e-3,
                          occupancy_every=10, far=3.0, lr_density=0.3, checkpoint_every=1000)
        first = fit(data, cfg.replace(iterations=20), split_frames(data, 0), rgb_only=True,
                    evaluate=False).field.geometry
        res = fit(data, cfg, split_frames(data, 0), rgb_only=True, evaluate=False)
    assert res.field.geometry.voxel_size == pytest.approx(0.1)
    fine_extent = res.field.geometry.bounds[1] - res.field.geometry.bounds[0]
    assert (fine_extent < first.bounds[1] - first.bounds[0]).any()  # the box was cropped
    assert float(res.field.occupancy.float().mean()) < 1.0  # empty space is skipped
    assert FieldConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
def test_cuda_without_a_gpu_is_a_clear_input_error():
    data = make_frames(size=32, n_points=1, yaws=4)[0]
    with pytest.raises(InputError, match="no CUDA GPU"):
        fit(data, FieldConfig(voxel_size=0.1, iterations=1), device="cuda")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_fit_and_fusion_run_on_the_gpu():
    from clr3d_core.features import fuse_features

    data, labels, _ = make_frames(size=32, n_points=1, yaws=8)
    cfg = FieldConfig(voxel_size=0.1, iterations=3, rays_per_step=512)
    for rgb_only in (False, True):
        res = fit(data, cfg.replace(coarse_levels=1, upsample_at=(2,), shrink_at=(1,))
                  if rgb_only else cfg, split_frames(data, 4), rgb_only=rgb_only,
                  device="cuda")
        assert res.field.density.device.type == "cuda"
        assert res.field.occupancy.device.type == "cuda"
    grid = fuse_features(res.field, data, np.eye(8, dtype=np.float32)[labels], cfg)
    assert len(grid.rows) > 0


def test_direct_total_variation_gradient_equals_autograd():
    geom = GridGeometry((0.0, 0.0, 0.0), 0.1, (7, 5, 4))
    field = make_field(geom, FieldConfig(voxel_size=0.1))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        field.density.copy_(torch.randn(field.density.shape, generator=g))
        field.colour.copy_(torch.randn(field.colour.shape, generator=g))
    (0.7 * field.total_variation()).backward()
    expected = [field.density.grad.clone(), field.colour.grad.clone()]
    for slab in (1 << 21, 40):  # one slab; slabs of 2 x-layers (the x-neighbours across them)
        field.density.grad = None
        field.colour.grad = torch.ones_like(field.colour)  # adds to an existing gradient
        field.add_total_variation_grad(0.7, slab_values=slab)
        torch.testing.assert_close(field.density.grad, expected[0])
        torch.testing.assert_close(field.colour.grad, expected[1] + 1.0)


def test_visible_bounds_leave_out_density_behind_an_opaque_wall():
    from clr3d_core.field.fit import visible_bounds

    cfg = FieldConfig(voxel_size=0.2, shrink_threshold=1e-3)
    field = make_field(GEOM, cfg)
    x = GEOM.node_points()[:, 0]
    wall, hidden = (x >= 0.8) & (x <= 1.0), (x >= 1.6) & (x <= 1.8)
    set_density_from_sigma(field, np.where(wall | hidden, 50.0, 1e-6))
    field.update_occupancy(1e-3)
    g = torch.Generator().manual_seed(0)
    o = torch.tensor([0.1, 0.8, 0.6]).repeat(500, 1)
    d = torch.cat([torch.ones(500, 1), 0.3 * (torch.rand(500, 2, generator=g) - 0.5)], 1)
    box = visible_bounds(field, cfg, o, d)
    assert field.occupied_bounds(1e-3)[1, 0] > 1.5  # the hidden slab is dense...
    assert 0.7 < box[1, 0] < 1.2  # ...but no ray sees it
    assert visible_bounds(field, cfg, o, -d) is None  # looking away: nothing seen
