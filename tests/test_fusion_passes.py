"""The two-pass fusion: chunking does not change the result, and every map is read once."""

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.features import fuse_features
from clr3d_core.features.fusion import FusionConfig
from clr3d_core.field import FieldConfig, fit, split_frames
from field_scene import N_LABELS, make_frames, one_torch_thread

CFG = FieldConfig(voxel_size=0.08, iterations=0, checkpoint_every=1000)


@pytest.fixture(scope="module")
def scene():
    with one_torch_thread():
        data, labels, room = make_frames(size=32, n_points=1, yaws=8)
        field = fit(data, CFG, split_frames(data, 0), evaluate=False).field
    return data, np.eye(N_LABELS, dtype=np.float32)[labels], field


class CountingMaps:
    """Feature maps computed on access (like an extractor), counting the reads per frame."""

    def __init__(self, maps, bad_frame=None):
        self.maps, self.bad_frame = maps, bad_frame
        self.reads = np.zeros(len(maps), int)

    def __len__(self):
        return len(self.maps)

    def __getitem__(self, i):
        self.reads[i] += 1
        m = self.maps[i]
        return m[:-1] if i == self.bad_frame else m


@pytest.mark.parametrize("fusion", [FusionConfig(), FusionConfig(surface_band=0.0)],
                         ids=["default", "all-samples"])
def test_chunk_size_does_not_change_the_fused_features(scene, fusion):
    data, onehot, field = scene
    with one_torch_thread():
        big = fuse_features(field, data, onehot, CFG, chunk=8192, fusion=fusion)
        small = fuse_features(field, data, onehot, CFG, chunk=97, fusion=fusion)
    np.testing.assert_array_equal(big.rows, small.rows)
    np.testing.assert_allclose(big.features, small.features, atol=1e-5)
    np.testing.assert_allclose(big.weight, small.weight, rtol=1e-5)
    assert big.features.dtype == np.float32
    if fusion.surface_band == 0:  # every node holds its rendering weight (none is filled)
        assert (big.weight > 0).all()


def test_each_map_is_read_once_and_a_bad_later_map_is_named(scene):
    data, onehot, field = scene
    maps = CountingMaps(onehot)
    with one_torch_thread():
        fuse_features(field, data, maps, CFG)
    np.testing.assert_array_equal(maps.reads, 1)
    with one_torch_thread(), pytest.raises(InputError, match="map 5"):
        fuse_features(field, data, CountingMaps(onehot, bad_frame=5), CFG)
