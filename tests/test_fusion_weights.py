"""The alignment weights of the fusion (FusionConfig): band and surface deposits."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import InputError
from clr3d_core.features import fuse_features
from clr3d_core.features.fusion import FusionConfig, _frame_samples
from clr3d_core.field.density_volume import DensityVolume
from field_scene import fused_room, fusion_config, one_torch_thread

CFG = fusion_config()
SURFACE = FusionConfig(deposit="surface")
BAND = FusionConfig(surface_band=1.0)
SAMPLES = FusionConfig(surface_band=0.0)  # every sample's rendering weight


@pytest.fixture(scope="module", autouse=True)
def _threads():
    with one_torch_thread():
        yield


@pytest.fixture(scope="module")
def scene():
    return fused_room()


@pytest.fixture(scope="module")
def grids(scene):
    data, onehot, _, field = scene
    return {name: fuse_features(field, data, onehot, CFG, fusion=f)
            for name, f in (("samples", SAMPLES), ("band", BAND), ("surface", SURFACE))}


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


def test_surface_deposit_labels_boundary_nodes_by_the_surface_they_hold(scene, grids):
    """Against the label of the closest true surface of each node: the surface deposit is at
    least as good as the rendering weights everywhere, and better on the nodes next to another
    label (box on floor, box against wall, floor meets wall)."""
    _, _, room, _ = scene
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


def test_surface_deposit_puts_each_ray_in_one_node(scene):
    data, _, _, field = scene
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


def test_fill_none_leaves_out_nodes_without_alignment_weight(scene, grids):
    data, onehot, _, field = scene
    grid = fuse_features(field, data, onehot, CFG, fusion=FusionConfig(deposit="surface",
                                                                       fill="none"))
    assert len(grid.rows) < len(grids["surface"].rows)
    assert np.isin(grid.rows, grids["surface"].rows).all()
    assert (grid.weight > 0).all()
    filled = grids["surface"].weight == 0
    assert filled.sum() == len(grids["surface"].rows) - len(grid.rows)


def test_the_default_is_every_samples_rendering_weight(scene, grids):
    data, onehot, _, field = scene
    assert FusionConfig() == SAMPLES
    assert FusionConfig().key() == {"deposit": "samples", "surface_band": 0.0, "fill": "nearest"}
    assert BAND.key() != FusionConfig().key()
    grid = fuse_features(field, data.subset(range(4)), onehot[:4], CFG)
    same = fuse_features(field, data.subset(range(4)), onehot[:4], CFG, fusion=SAMPLES)
    np.testing.assert_array_equal(grid.rows, same.rows)
    np.testing.assert_array_equal(grid.features, same.features)


def test_a_wide_band_keeps_the_rendering_weights(scene, grids):
    data, onehot, _, field = scene
    wide = fuse_features(field, data, onehot, CFG, fusion=FusionConfig(surface_band=100.0))
    np.testing.assert_array_equal(wide.rows, grids["samples"].rows)
    np.testing.assert_allclose(wide.features, grids["samples"].features, atol=1e-6)


@pytest.mark.parametrize("fusion", [BAND, SURFACE])
def test_the_fused_features_minimise_the_weighted_l2_loss(scene, fusion):
    """Perturbing the fused features can only raise the loss with the chosen weights w'."""
    data, _, _, field = scene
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
