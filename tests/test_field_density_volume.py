"""The frozen density volume agrees with the training path's alpha and compositing."""

import numpy as np
import torch

from clr3d_core.field import FieldConfig, GridGeometry
from clr3d_core.field.density_volume import DensityVolume
from clr3d_core.field.grid import corners
from clr3d_core.field.model import make_field, set_density_from_sigma
from clr3d_core.field.render import composite

# a non-cubic grid, so that an axis-order mistake cannot cancel out
GEOM = GridGeometry((-0.5, 0.2, 1.0), 0.1, (9, 7, 5))


def _random_field(seed=0):
    rng = np.random.default_rng(seed)
    field = make_field(GEOM, FieldConfig(voxel_size=0.1))
    set_density_from_sigma(field, rng.uniform(1e-3, 3.0, GEOM.n_nodes))
    field.update_occupancy(0.3, dilate=0)  # leave some nodes unoccupied
    return field


def _points(n, seed=1, margin=0.15):
    lo, hi = GEOM.bounds
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.uniform(lo - margin, hi + margin, (n, 3)).astype(np.float32))


def test_alpha_matches_the_training_lookup_inside_outside_and_unoccupied():
    field = _random_field()
    assert 0.2 < float(field.occupancy.float().mean()) < 0.95
    pts = _points(4000)
    step = torch.full((len(pts),), 0.5)
    with torch.no_grad():
        c = corners(GEOM, pts)
        expected = field.alpha(c, step)
        expected = torch.where(field.occupied_at(pts), expected, torch.zeros_like(expected))
        got = DensityVolume(field).alpha(pts, step)
    assert bool((~c.inside).any()) and bool((expected == 0).any())
    torch.testing.assert_close(got, expected, atol=1e-5, rtol=1e-4)


def test_weights_match_the_compositor_and_nearest_rows_the_rounded_nodes():
    field = _random_field(2)
    g = torch.Generator().manual_seed(0)
    o = torch.tensor([[-0.4, 0.3, 1.1]]).repeat(64, 1)
    d = torch.nn.functional.normalize(torch.rand(64, 3, generator=g) + 0.2, dim=1)
    t = torch.linspace(0.0, 1.0, 20)[None].repeat(64, 1)
    steps = torch.full_like(t, 1.0 / 19)
    with torch.no_grad():
        w = DensityVolume(field).weights(o, d, t, steps)
        out = composite(field, o, d, t, steps, fast_alpha_threshold=0.0)
    torch.testing.assert_close(w.sum(1), out.acc, atol=1e-5, rtol=1e-4)
    pts = _points(300, margin=0.0)
    rows = DensityVolume(field).nearest_rows(pts).numpy()
    ijk = np.round((pts.numpy() - np.asarray(GEOM.origin)) / GEOM.voxel_size).astype(int)
    np.testing.assert_array_equal(rows, GEOM.flat_index(ijk))
