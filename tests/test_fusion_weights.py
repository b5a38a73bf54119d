"""The alignment weights of the fusion (FusionConfig): band and surface deposits, and what the
nodes without alignment weight get (fill: the nearest within a radius, their own rendering-
weighted mean, or nothing)."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import InputError
from clr3d_core.features import fuse_features
from clr3d_core.features.fusion import FILLS, FusionConfig, _frame_samples
from clr3d_core.field.density_volume import DensityVolume
from field_scene import fusion_config, one_torch_thread

CFG = fusion_config()
SURFACE = FusionConfig(deposit="surface", fill_radius=0.0)  # the nearest fill without a limit
BAND = FusionConfig(surface_band=1.0, fill_radius=0.0)
SAMPLES = FusionConfig(surface_band=0.0)  # every sample's rendering weight
BAND_RENDERING = FusionConfig(surface_band=1.0, fill="rendering")
SURFACE_RENDERING = FusionConfig(deposit="surface", fill="rendering")


@pytest.fixture(scope="module", autouse=True)
def _threads():
    with one_torch_thread():
        yield


@pytest.fixture(scope="module")
def grids(fused_scene):
    data, onehot, _, field = fused_scene
    return {name: fuse_features(field, data, onehot, CFG, fusion=f)
            for name, f in (("samples", SAMPLES), ("band", BAND), ("surface", SURFACE),
                            ("band_rendering", BAND_RENDERING),
                            ("surface_rendering", SURFACE_RENDERING))}


def _boundary(grid, truth):
    """(M,) bool: some 26-neighbour of the node holds another nearest-surface label."""
    from scipy.spatial import cKDTree

    pts = grid.points()
    pairs = cKDTree(pts).query_pairs(1.8 * grid.geometry.voxel_size, output_type="ndarray")
    diff = truth[pairs[:, 0]] != truth[pairs[:, 1]]
    out = np.zeros(len(pts), bool)
    out[pairs[diff].reshape(-1)] = True
    return out


@pytest.mark.parametrize("kwargs", [{"deposit": "splat"}, {"surface_band": -1.0},
                                    {"fill": "zero"}])
def test_bad_options_are_refused(kwargs):
    with pytest.raises(InputError, match="fusion"):
        FusionConfig(**kwargs)


def test_every_choice_stores_the_nodes_the_rendering_weights_reach(grids):
    rows = grids["samples"].rows
    np.testing.assert_array_equal(grids["band"].rows, rows)
    # the surface deposit may add the few nodes that hold a surface point but got too little
    # rendering weight
    assert np.isin(rows, grids["surface"].rows).all()
    assert len(grids["surface"].rows) <= 1.01 * len(rows)
    for name in ("band", "surface"):
        np.testing.assert_allclose(grids[name].features.sum(1), 1.0, atol=1e-4)


def test_surface_deposit_labels_boundary_nodes_by_the_surface_they_hold(fused_scene, grids):
    """Against the label of the closest true surface of each node: the surface deposit is at
    least as good as the rendering weights everywhere, and better on the nodes next to another
    label (box on floor, box against wall, floor meets wall)."""
    _, _, room, _ = fused_scene
    rows = grids["samples"].rows
    truth = room.label_at(grids["samples"].points())
    edge = _boundary(grids["samples"], truth)
    assert edge.mean() > 0.1
    right = {k: g.features[np.searchsorted(g.rows, rows)].argmax(1) == truth
             for k, g in grids.items()}
    assert right["surface"].mean() >= 0.95
    assert right["surface"].mean() >= right["samples"].mean()
    assert right["surface"][edge].mean() > right["samples"][edge].mean()
    assert right["band"][edge].mean() >= right["samples"][edge].mean() - 0.01


def test_surface_deposit_puts_each_ray_in_one_node(fused_scene):
    data, _, _, field = fused_scene
    volume = DensityVolume(field)
    slot_of = torch.arange(field.geometry.n_nodes)
    pairs = list(_frame_samples(volume, data, 0, (24, 24), slot_of, CFG, None, 4096, 1e-2,
                                SURFACE))
    ray = torch.cat([p[0] for p in pairs])
    w = torch.cat([p[2] for p in pairs])
    kept = ray[w > 0]
    assert len(kept) > 0 and len(kept) == len(torch.unique(kept))
    # the rendering-weight pairs still say which nodes the ray reaches (with weight 0)
    assert (w == 0).sum() >= len(kept)


def test_fill_none_leaves_out_nodes_without_alignment_weight(fused_scene, grids):
    data, onehot, _, field = fused_scene
    grid = fuse_features(field, data, onehot, CFG, fusion=FusionConfig(deposit="surface",
                                                                       fill="none"))
    assert len(grid.rows) < len(grids["surface"].rows)
    assert np.isin(grid.rows, grids["surface"].rows).all()
    assert (grid.weight > 0).all()
    filled = grids["surface"].weight == 0
    assert filled.sum() == len(grids["surface"].rows) - len(grid.rows)


def test_the_default_is_a_one_voxel_band_with_a_near_fill(fused_scene, grids):
    data, onehot, _, field = fused_scene
    default = FusionConfig(surface_band=1.0, fill="nearest", fill_radius=1.5)
    assert FusionConfig() == default
    assert FusionConfig().key() == {"deposit": "samples", "surface_band": 1.0, "fill": "nearest",
                                    "fill_radius": 1.5}
    assert BAND.key() != FusionConfig().key() and SAMPLES.key() != FusionConfig().key()
    grid = fuse_features(field, data.subset(range(4)), onehot[:4], CFG)
    same = fuse_features(field, data.subset(range(4)), onehot[:4], CFG, fusion=default)
    np.testing.assert_array_equal(grid.rows, same.rows)
    np.testing.assert_array_equal(grid.features, same.features)


def test_a_wide_band_keeps_the_rendering_weights(fused_scene, grids):
    data, onehot, _, field = fused_scene
    wide = fuse_features(field, data, onehot, CFG, fusion=FusionConfig(surface_band=100.0))
    np.testing.assert_array_equal(wide.rows, grids["samples"].rows)
    np.testing.assert_allclose(wide.features, grids["samples"].features, atol=1e-6)


@pytest.mark.parametrize("fusion", [SAMPLES, BAND, SURFACE], ids=["samples", "band", "surface"])
def test_the_fused_features_minimise_the_weighted_l2_loss(fused_scene, fusion):
    """Perturbing the fused features can only raise the loss with the chosen weights w' (with
    every sample's rendering weight: the paper's L2 alignment loss, whose minimiser the
    rendering-weighted mean is)."""
    data, _, _, field = fused_scene
    volume = DensityVolume(field)
    sub = data.subset(range(6))
    maps = np.random.default_rng(0).normal(size=(6, 12, 12, 5)).astype(np.float32)
    grid = fuse_features(field, sub, maps, CFG, min_weight=0.0,
                         fusion=FusionConfig(deposit=fusion.deposit,
                                             surface_band=fusion.surface_band, fill="none"))
    slot_of = torch.full((field.geometry.n_nodes,), -1, dtype=torch.int64)
    slot_of[torch.from_numpy(grid.rows)] = torch.arange(len(grid.rows))

    def loss(feats):
        total = 0.0
        for i in range(sub.n):
            fmap = torch.from_numpy(maps[i]).reshape(-1, 5)
            for ray, slot, w in _frame_samples(volume, sub, i, (12, 12), slot_of, CFG, None,
                                               4096, 0.0, fusion):
                total += float((w[:, None] * (feats[slot] - fmap[ray]) ** 2).sum())
        return total

    best = torch.from_numpy(grid.features)
    base = loss(best)
    for scale in (0.05, 0.2):
        noise = torch.from_numpy(np.random.default_rng(1).normal(size=best.shape)).float()
        assert loss(best + scale * noise) > base


def test_rendering_is_a_fill_choice_and_the_default_fill_is_the_nearest_within_a_radius():
    assert "rendering" in FILLS
    assert FusionConfig().fill == "nearest" and FusionConfig().fill_radius == 1.5
    assert BAND_RENDERING.key() == {"deposit": "samples", "surface_band": 1.0,
                                    "fill": "rendering", "fill_radius": 1.5}
    with pytest.raises(InputError, match="fill"):
        FusionConfig(fill="rendered")


def test_band_nodes_keep_the_band_and_the_others_their_rendering_weighted_mean(grids):
    """Nodes some band weight reaches hold the band's mean; the nodes it misses (weight 0 with
    the nearest fill) hold exactly what the default weights give them, not a neighbour's."""
    samples, band, mixed = grids["samples"], grids["band"], grids["band_rendering"]
    np.testing.assert_array_equal(mixed.rows, samples.rows)
    missed = band.weight == 0
    assert 0.02 < missed.mean() < 0.9  # the fixture has both kinds of nodes
    np.testing.assert_allclose(mixed.features[~missed], band.features[~missed], atol=1e-5)
    np.testing.assert_allclose(mixed.features[missed], samples.features[missed], atol=1e-5)
    np.testing.assert_allclose(mixed.weight[~missed], band.weight[~missed], rtol=1e-5)
    np.testing.assert_allclose(mixed.weight[missed], samples.weight[missed], rtol=1e-4)
    assert (mixed.weight > 0).all()
    # the nearest fill copies another node's features into the missed nodes: they differ
    assert np.abs(band.features[missed] - samples.features[missed]).max() > 0.1


def test_surface_deposit_with_rendering_fill(grids):
    surface, mixed, samples = (grids["surface"], grids["surface_rendering"],
                               grids["samples"])
    np.testing.assert_array_equal(mixed.rows, surface.rows)
    missed = surface.weight == 0
    assert missed.any()
    np.testing.assert_allclose(mixed.features[~missed], surface.features[~missed], atol=1e-5)
    at = np.searchsorted(samples.rows, mixed.rows[missed])
    np.testing.assert_allclose(mixed.features[missed], samples.features[at], atol=1e-5)
    np.testing.assert_allclose(mixed.features.sum(1), 1.0, atol=1e-4)


def test_the_rendering_weights_come_with_the_pairs(fused_scene):
    """_frame_samples(rendering=True) adds each pair's rendering weight; the band weight of a
    pair never exceeds it."""
    data, _, _, field = fused_scene
    volume = DensityVolume(field)
    slot_of = torch.arange(field.geometry.n_nodes)
    plain = list(_frame_samples(volume, data, 0, (24, 24), slot_of, CFG, None, 4096, 1e-2, BAND))
    both = list(_frame_samples(volume, data, 0, (24, 24), slot_of, CFG, None, 4096, 1e-2, BAND,
                               rendering=True))
    for (r0, s0, w0), (r1, s1, w1, wr) in zip(plain, both):
        assert torch.equal(r0, r1) and torch.equal(s0, s1) and torch.equal(w0, w1)
        assert (wr > 0).all() and (w1 <= wr + 1e-6).all()
        assert (w1 < wr - 1e-6).any() or (w1 == 0).any()


def test_fill_radius_is_in_the_key_and_decides_the_fallback():
    assert FusionConfig().key()["fill_radius"] == 1.5 and BAND.key()["fill_radius"] == 0.0
    assert FusionConfig().falls_back() and BAND_RENDERING.falls_back()
    assert FusionConfig(deposit="surface").falls_back()
    assert not BAND.falls_back()
    assert not SAMPLES.falls_back()  # every node a ray reaches has its rendering weight
    with pytest.raises(InputError, match="fill_radius"):
        FusionConfig(fill_radius=-1.0)


def test_fill_radius_copies_near_nodes_and_keeps_far_ones_their_own_mean(fused_scene, grids):
    """A radius below one voxel falls back everywhere (= fill 'rendering'), a huge one never
    (= the nearest fill); in between, only the missed nodes farther than the radius from
    every band-weighted node keep their rendering-weighted mean."""
    from scipy.spatial import cKDTree

    data, onehot, _, field = fused_scene
    band, mixed, samples = grids["band"], grids["band_rendering"], grids["samples"]
    tiny, huge, mid = (fuse_features(field, data, onehot, CFG,
                                     fusion=FusionConfig(surface_band=1.0, fill_radius=r))
                       for r in (0.5, 1e6, 1.0))
    np.testing.assert_allclose(tiny.features, mixed.features, atol=1e-6)
    np.testing.assert_allclose(huge.features, band.features, atol=1e-6)
    missed = band.weight == 0
    ijk = field.geometry.unflat_index(band.rows)
    dist, _ = cKDTree(ijk[~missed]).query(ijk[missed])
    far = np.zeros(len(missed), bool)
    far[np.flatnonzero(missed)[dist > 1.0 + 1e-6]] = True
    assert far.any() and (missed & ~far).any()
    np.testing.assert_allclose(mid.features[far], samples.features[far], atol=1e-5)
    np.testing.assert_allclose(mid.features[~far], band.features[~far], atol=1e-5)
