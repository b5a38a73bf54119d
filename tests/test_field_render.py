"""Analytic checks of the field's grid lookup and volume rendering."""

import math

import numpy as np
import pytest
import torch

from clr3d_core.field import FieldConfig, GridGeometry
from clr3d_core.field.grid import corners, lookup, upsample_table
from clr3d_core.field.model import make_field, set_density_from_sigma
from clr3d_core.field.render import render_band, render_march



@pytest.fixture(autouse=True)
def _no_grad():
    with torch.no_grad():
        yield


GEOM = GridGeometry((0.0, 0.0, 0.0), 0.1, (11, 11, 11))  # the unit cube, 10 cm voxels


def _uniform_field(sigma: float, rgb=(0.2, 0.4, 0.6)):
    cfg = FieldConfig(voxel_size=0.1)
    field = make_field(GEOM, cfg)
    set_density_from_sigma(field, np.full(GEOM.n_nodes, sigma))
    with torch.no_grad():
        field.colour[:] = torch.logit(torch.tensor(rgb))
    return field


def test_geometry_conventions():
    g = GridGeometry.from_bounds(np.array([[0, 0, 0], [1.0, 0.5, 0.25]]), 0.05)
    assert g.shape == (21, 11, 6)
    np.testing.assert_allclose(g.bounds, [[0, 0, 0], [1.0, 0.5, 0.25]])
    pts = g.node_points()
    rows = g.flat_index(np.array([[3, 4, 5]]))
    np.testing.assert_allclose(pts[rows[0]], [0.15, 0.2, 0.25])
    np.testing.assert_array_equal(g.unflat_index(rows), [[3, 4, 5]])
    up = g.upsampled()
    assert up.shape == (41, 21, 11)
    np.testing.assert_allclose(up.bounds, g.bounds)


def test_trilinear_lookup_is_exact_on_linear_functions_and_has_the_right_gradient():
    pts = GEOM.node_points()
    table = torch.tensor(pts @ np.array([1.0, -2.0, 0.5]) + 0.3, dtype=torch.float32)[:, None]
    q = torch.rand(500, 3, generator=torch.Generator().manual_seed(0))
    c = corners(GEOM, q)
    out = lookup(table, c)[:, 0]
    want = q.double().numpy() @ np.array([1.0, -2.0, 0.5]) + 0.3
    np.testing.assert_allclose(out.numpy(), want, atol=1e-5)
    # gradient of the hand-written backward equals autograd through a plain gather
    torch.set_grad_enabled(True)
    t1 = table.clone().requires_grad_(True)
    t2 = table.clone().requires_grad_(True)
    g = torch.randn(500, 1)
    (lookup(t1, c) * g).sum().backward()
    ((t2[c.rows] * c.weights[..., None]).sum(1) * g).sum().backward()
    np.testing.assert_allclose(t1.grad.numpy(), t2.grad.numpy(), atol=1e-5)
    up = upsample_table(table, GEOM)
    c_up = corners(GEOM.upsampled(), q)
    np.testing.assert_allclose(lookup(up, c_up)[:, 0].numpy(), want, atol=1e-5)


@pytest.mark.parametrize("sigma", [0.5, 2.0])
def test_uniform_density_gives_the_analytic_opacity(sigma):
    field = _uniform_field(sigma)
    # rays along +x from x=0.05 through the cube: inside for 0.95 m of the 1 m box
    o = torch.tensor([[0.0, 0.5, 0.5], [0.0, 0.3, 0.7]])
    d = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = render_march(field, o, d, step_m=0.01, near=0.05, far=5.0)
    length_vox = 0.95 / 0.1
    want = 1.0 - math.exp(-sigma * length_vox)
    np.testing.assert_allclose(out.acc.numpy(), want, rtol=1e-3)
    np.testing.assert_allclose(out.rgb.numpy(), want * np.array([[0.2, 0.4, 0.6]] * 2),
                               rtol=1e-3)
    # a band of half-width 0.2 m, 21 samples: 21 steps of 0.02 m = 0.42 m
    band = render_band(field, o, d, torch.tensor([0.5, 0.5]), 0.2, 21)
    np.testing.assert_allclose(band.acc.numpy(), 1 - math.exp(-sigma * 4.2), rtol=1e-3)


def test_empty_space_is_skipped_and_renders_background():
    field = _uniform_field(1.0)
    field.occupancy[:] = False
    o = torch.tensor([[0.0, 0.5, 0.5]])
    d = torch.tensor([[1.0, 0.0, 0.0]])
    out = render_march(field, o, d, step_m=0.01, near=0.05, far=5.0, background=1.0)
    assert float(out.acc) == 0.0
    np.testing.assert_allclose(out.rgb.numpy(), [[1.0, 1.0, 1.0]])


def test_opaque_slab_depth():
    """A solid half-space x >= 0.6 renders depth 0.6 seen along +x."""
    field = _uniform_field(1e-4)
    sigma = np.where(GEOM.node_points()[:, 0] >= 0.6 - 1e-9, 200.0, 1e-4)
    set_density_from_sigma(field, sigma)
    o = torch.tensor([[0.0, 0.5, 0.5]])
    d = torch.tensor([[1.0, 0.0, 0.0]])
    out = render_march(field, o, d, step_m=0.005, near=0.01, far=5.0)
    assert float(out.acc) > 0.99
    # post-activation: the raw values are interpolated between the last empty node (0.5) and
    # the first solid one (0.6), and the softplus makes the surface sharp inside that voxel
    assert 0.5 < float(out.depth) < 0.6
