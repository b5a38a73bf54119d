"""Grounding concepts in voxel features through text embeddings (FILTER, synonyms)."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.grounding import Grounder, GroundingConfig, default_vocabulary

from features_text_model import HashTextEncoder, shared_text_encoder


def _voxels(embed, labels, per=5, seed=0):
    """Voxel features = the label's text embedding plus a little noise, ``per`` voxels each,
    and two empty (zero) voxels at the end."""
    rng = np.random.default_rng(seed)
    t = embed(labels)
    f = np.repeat(t, per, 0) + 0.02 * rng.standard_normal((len(labels) * per, t.shape[1]))
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    return np.vstack([f, np.zeros((2, t.shape[1]))]).astype(np.float32)


def test_filter_finds_the_concept_and_its_synonym():
    enc = shared_text_encoder()
    labels = ["sofa", "tv", "refrigerator", "bed", "wall", "floor"]
    feats = _voxels(enc.encode, labels)
    g = Grounder(feats, enc.encode)  # the default vocabulary: categories + structures
    assert set(labels) <= set(g.vocabulary) and "window" in g.vocabulary
    np.testing.assert_array_equal(g.filter("sofa"), np.arange(0, 5))
    np.testing.assert_array_equal(g.filter("Couch"), np.arange(0, 5))       # never trained on
    np.testing.assert_array_equal(g.filter("television"), np.arange(5, 10))
    np.testing.assert_array_equal(g.filter("fridge"), np.arange(10, 15))
    s = g.ground("couch")
    assert "sofa" not in s.competitors and "bed" in s.competitors
    assert s.count == 5 and s.probability[:5].min() > 0.5 and s.probability[5:].max() < 0.5
    assert not s.selected[-2:].any()                                         # empty voxels
    # the cached-softmax path of ground() equals the direct one of probability()
    np.testing.assert_allclose(s.probability, g.probability("couch", feats), atol=1e-5)
    np.testing.assert_allclose(g.ground("bed").probability, g.probability("bed", feats),
                               atol=1e-5)
    lab = g.label_voxels()
    assert [g.vocabulary[i] for i in lab[:-2:5]] == labels and (lab[-2:] == -1).all()


def test_threshold_and_validation():
    text = HashTextEncoder()
    feats = _voxels(text.encode, ["cup", "bowl"], per=3)
    strict = Grounder(feats, text.encode, ["cup", "bowl", "vase"],
                      GroundingConfig(threshold=1.0))
    assert strict.ground("cup").count == 0
    loose = Grounder(feats, text.encode, ["cup", "bowl", "vase"], GroundingConfig(threshold=0.3))
    np.testing.assert_array_equal(loose.filter("cup"), [0, 1, 2])
    with pytest.raises(InputError):
        GroundingConfig(threshold=2.0)
    with pytest.raises(InputError, match="same"):
        Grounder(feats[:, :10], text.encode, ["cup"])
    with pytest.raises(InputError):
        loose.ground("   ")
    assert len(default_vocabulary()) == len(set(default_vocabulary()))
