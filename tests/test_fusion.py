"""Feature fusion into the voxel grid: the one-hot ground-truth label test and the file format."""

import numpy as np
import pytest
import torch

from clr3d_core.errors import InputError, SceneError
from clr3d_core.features import fuse_features, load_feature_grid, refine_l1, save_feature_grid
from clr3d_core.features.fusion import as_stored
from field_scene import N_LABELS, fusion_config, one_torch_thread

CFG = fusion_config()


@pytest.fixture(scope="module", autouse=True)
def _threads():
    with one_torch_thread():
        yield


def _agreement(grid, room):
    return float((grid.features.argmax(1) == room.label_at(grid.points())).mean())


def test_one_hot_labels_fuse_to_the_ground_truth_labels(fused_scene):
    data, onehot, room, field = fused_scene
    grid = fuse_features(field, data, onehot, CFG)
    assert grid.dim == N_LABELS
    # stored only on occupied voxels, and a good share of them
    assert field.occupancy[torch.from_numpy(grid.rows)].all()
    assert len(grid.rows) > 5000
    np.testing.assert_allclose(grid.features.sum(1), 1.0, atol=1e-4)  # weighted means
    assert _agreement(grid, room) >= 0.95
    # without depth the samples are placed by ray-casting the field's iso-surface; half-size maps
    grid_rgb = fuse_features(field, data.without_depth(), onehot[:, ::2, ::2], CFG)
    assert _agreement(grid_rgb, room) >= 0.95
    refined = refine_l1(grid, field, data, onehot, CFG, iterations=2, frames_per_step=3)
    assert refined.rows.shape == grid.rows.shape
    assert _agreement(refined, room) >= 0.95


def test_feature_grid_round_trip_and_query(tmp_path, fused_scene):
    data, onehot, room, field = fused_scene
    grid = fuse_features(field, data.subset(range(4)), onehot[:4], CFG)
    path = tmp_path / "features.npz"
    save_feature_grid(path, grid)
    back = load_feature_grid(path)
    np.testing.assert_array_equal(back.rows, grid.rows)
    # features are kept in float16: exactly what as_stored gives, within 1e-3 of the fused ones
    np.testing.assert_array_equal(back.features, as_stored(grid).features)
    assert back.features.dtype == np.float32
    np.testing.assert_allclose(back.features, grid.features, atol=1e-3)
    assert back.geometry == grid.geometry
    feats, found = back.query(np.concatenate([grid.points()[:10], [[-50.0, 0.0, 0.0]]]))
    assert found[:10].all() and not found[10]
    np.testing.assert_allclose(feats[:10], grid.features[:10])
    with pytest.raises(SceneError, match="no feature grid"):
        load_feature_grid(tmp_path / "nothing.npz")


def test_bad_feature_maps_are_refused(fused_scene):
    data, onehot, _, field = fused_scene
    with pytest.raises(InputError, match="feature maps"):
        fuse_features(field, data, onehot[:3], CFG)
    with pytest.raises(InputError, match=r"\(h, w, D\)"):
        fuse_features(field, data, onehot[..., 0], CFG)
