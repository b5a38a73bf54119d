"""The context head inside grounding: ``head="none"`` gives the pooled features back, a head
refines them to unit features in text space, and other extractors are never refined."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def zero_head(tmp_path_factory):
    from clr3d_core.grounding.context_head import ContextHead

    path = tmp_path_factory.mktemp("head") / "head.pt"
    ContextHead().save(path)  # residual initialised to zero: output = unit pooled direction
    return path


def test_head_none_is_the_pooled_grid_and_a_head_refines_it(tiny_scene, zero_head):
    from clr3d_core.features.extractors import get_extractor
    from clr3d_core.grounding.scene_features import scene_features
    from clr3d_core.grounding.superpoints import pool_features
    from clr3d_core.scene import load_scene

    scene = load_scene(tiny_scene(n=4, size=32))
    ext = get_extractor("lseg", stride=2)
    plain = scene_features(scene, ext, "lseg", 2, iterations=2, head="none")
    np.testing.assert_allclose(plain.grid.features,
                               pool_features(plain.fused.features, plain.superpoints,
                                             plain.fused.weight), atol=1e-6)
    assert plain.head == {"context_head": None}
    refined = scene_features(scene, ext, "lseg", 2, iterations=2, head=str(zero_head))
    assert refined.head["context_head"] and refined.head != plain.head
    f, p = refined.grid.features, plain.grid.features
    assert f.shape == p.shape
    nonzero = np.linalg.norm(p, axis=1) > 0
    np.testing.assert_allclose(np.linalg.norm(f[nonzero], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(f[nonzero], p[nonzero] / np.linalg.norm(p[nonzero], axis=1,
                                                                       keepdims=True),
                               atol=1e-5)
    assert any("context head" in n for n in refined.notes)
    # the segmentation source's lseg labels are the argmax of the same refined features
    from clr3d_core.grounding.concepts import default_vocabulary
    from clr3d_core.segment.sources import field_voxels

    ls = field_voxels(scene, iterations=2, features="lseg", head=str(zero_head))
    text = ext.text_embeddings(default_vocabulary())
    want = np.where(nonzero, (f @ text.T).argmax(1), -1)
    np.testing.assert_array_equal(ls.voxels.labels, want)
    assert ls.voxels.label_names == default_vocabulary()
    again = field_voxels(scene, iterations=2, features="lseg", head=str(zero_head))
    assert any("reused the fused labels" in n for n in again.notes)
    other = field_voxels(scene, iterations=2, features="lseg", head="none")
    assert not any("reused the fused labels" in n for n in other.notes)


def test_a_grid_just_fused_grounds_as_its_cache_will(tiny_scene):
    """The cache keeps features in float16; the grid handed on right after fusing is rounded the
    same way, so a fresh prepare and a cached one see the same numbers."""
    from clr3d_core.features.extractors import get_extractor
    from clr3d_core.grounding.scene_features import scene_features
    from clr3d_core.scene import load_scene

    scene = load_scene(tiny_scene(n=4, size=32))
    ext = get_extractor("lseg", stride=2)
    fresh = scene_features(scene, ext, "lseg", 2, iterations=2, head="none")
    again = scene_features(scene, ext, "lseg", 2, iterations=2, head="none")
    assert any("reused the feature grid" in n for n in again.notes)
    np.testing.assert_array_equal(again.fused.features, fresh.fused.features)
    np.testing.assert_array_equal(again.grid.features, fresh.grid.features)
