"""Superpoints (clr3d_core.grounding.superpoints): the over-segmentation keeps differently
coloured touching objects apart, and pooling over it recovers noisy per-voxel labels."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.grounding import Grounder
from clr3d_core.grounding.concepts import distinct_rows
from clr3d_core.grounding.superpoints import (SuperpointConfig, Superpoints, density_normals,
                                              edge_weights, felzenszwalb, lattice_edges,
                                              pool_features, pool_rows, pooled_per_voxel)


def _two_boxes():
    """Two touching 6x6x6 voxel boxes side by side along x: a red one (label 0) and a blue one
    (label 1). Returns (ijk (M, 3), colours (M, 3), labels (M,))."""
    ijk = np.stack(np.meshgrid(np.arange(12), np.arange(6), np.arange(6), indexing="ij"),
                   -1).reshape(-1, 3)
    labels = (ijk[:, 0] >= 6).astype(np.int64)
    colours = np.where(labels[:, None] == 0, [0.8, 0.2, 0.2], [0.2, 0.2, 0.8])
    return ijk, colours, labels


def _segments(ijk, colours, cfg=SuperpointConfig()):
    edges = lattice_edges(ijk)
    w = edge_weights(edges, colours, None, None, cfg)
    return felzenszwalb(len(ijk), edges, w, cfg.scale, cfg.min_size)


def test_lattice_edges_are_the_26_neighbourhood_once():
    ijk = np.stack(np.meshgrid(*[np.arange(3)] * 3, indexing="ij"), -1).reshape(-1, 3)
    edges = lattice_edges(ijk[::-1])  # order of the nodes does not matter
    assert len(edges) == len({tuple(sorted(e)) for e in edges.tolist()})
    centre = int(np.flatnonzero((ijk[::-1] == 1).all(1))[0])
    assert ((edges == centre).any(1)).sum() == 26
    d = np.abs(ijk[::-1][edges[:, 0]] - ijk[::-1][edges[:, 1]])
    assert d.max() == 1 and d.sum(1).min() == 1
    with pytest.raises(InputError):
        lattice_edges(np.zeros((4, 2), np.int64))


def test_touching_objects_of_different_colour_stay_separate():
    ijk, colours, labels = _two_boxes()
    sp = _segments(ijk, colours)
    # every segment lies in one box, and each box is one segment
    for s in range(sp.count):
        assert len(np.unique(labels[sp.segment == s])) == 1
    assert sp.count == 2
    # the same boxes in one colour merge: colour is what keeps them apart
    same = _segments(ijk, np.full_like(colours, 0.5))
    assert same.count == 1


def test_pooling_recovers_noisy_labels():
    ijk, colours, labels = _two_boxes()
    rng = np.random.default_rng(0)
    # per-voxel scores for 3 labels: the right one plus noise strong enough to flip a third
    scores = np.eye(3)[labels] + rng.normal(0.0, 0.8, (len(labels), 3))
    noisy = scores.argmax(1)
    assert (noisy != labels).mean() > 0.25
    sp = _segments(ijk, colours + rng.normal(0.0, 0.01, colours.shape))
    pooled = pooled_per_voxel(scores, sp).argmax(1)
    assert (pooled == labels).all()
    # with pooling off each voxel keeps its noisy label
    off = pooled_per_voxel(scores, Superpoints(np.arange(len(labels)), len(labels)))
    assert (off.argmax(1) == noisy).all()


def test_pooled_features_keep_their_length_and_ground_per_segment():
    ijk, colours, labels = _two_boxes()
    rng = np.random.default_rng(1)
    text = np.eye(4, dtype=np.float32)  # words "a", "b", "c", "d" on the axes

    def embed(words):
        return text[["abcd".index(w) for w in words]]

    feats = text[labels] + rng.normal(0.0, 0.7, (len(labels), 4)).astype(np.float32)
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)
    sp = _segments(ijk, colours)
    pooled = pool_features(feats, sp)
    assert np.allclose(np.linalg.norm(pooled, axis=1), 1.0, atol=1e-5)
    per_voxel = Grounder(feats, embed, vocabulary=("a", "b", "c", "d"))
    grounded = Grounder(pooled, embed, vocabulary=("a", "b", "c", "d"))
    assert (per_voxel.label_voxels() != labels).mean() > 0.2
    assert (grounded.label_voxels() == labels).all()
    assert grounded._rep.shape[0] == 2  # scored once per segment
    sel = grounded.ground("b").selected
    assert (sel == (labels == 1)).all()
    prob = grounded.ground("a").probability
    assert prob.shape == (len(labels),) and np.allclose(prob[labels == 0], prob[0])


def test_felzenszwalb_min_size_and_validation():
    # a chain 0-1-2-3-4 with one expensive edge 2-3: scale small gives {0,1,2} and {3,4};
    # min_size 3 then merges the pair into the triple
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 4]])
    w = np.array([0.0, 0.0, 5.0, 0.0])
    sp = felzenszwalb(5, edges, w, scale=0.1)
    assert sp.count == 2 and sp.segment.tolist() == [0, 0, 0, 1, 1]
    assert felzenszwalb(5, edges, w, scale=0.1, min_size=3).count == 1
    assert felzenszwalb(5, edges, w, scale=100.0).count == 1
    with pytest.raises(InputError):
        felzenszwalb(3, edges, w, scale=1.0)
    with pytest.raises(InputError):
        SuperpointConfig(scale=-1.0)
    with pytest.raises(InputError):
        SuperpointConfig(min_size=0)


def test_pool_rows_weights_and_density_normals():
    seg = np.array([0, 0, 1])
    vals = np.array([[1.0], [3.0], [5.0]])
    assert np.allclose(pool_rows(vals, seg, np.array([3.0, 1.0, 0.0])), [[1.5], [5.0]])
    # a density that grows along +z has normals along z
    sigma = np.broadcast_to(np.arange(5.0)[None, None, :], (4, 4, 5)).copy()
    n = density_normals(sigma, np.array([[1, 1, 2], [0, 3, 0], [3, 0, 4]]))
    assert np.allclose(np.abs(n), [[0, 0, 1]] * 3)
    assert np.allclose(density_normals(np.ones((3, 3, 3)), np.array([[1, 1, 1]])), 0.0)


def test_distinct_rows_groups_only_equal_rows():
    rng = np.random.default_rng(2)
    base = rng.normal(size=(5, 32)).astype(np.float32)
    feats = base[rng.integers(0, 5, 40)]
    # a row that differs from another in one column keeps its own row
    twin = feats[0].copy()
    twin[1] += 1.0
    feats = np.vstack([feats, twin])
    rep, inv = distinct_rows(feats)
    assert inv is not None and np.array_equal(rep[inv], feats)
    assert len(rep) <= 7
    rep2, inv2 = distinct_rows(rng.normal(size=(10, 8)).astype(np.float32))
    assert inv2 is None and len(rep2) == 10


def test_field_superpoints_split_a_red_and_a_blue_box_of_a_field():
    """A real field: two touching boxes of density, one red and one blue, on a 4 cm lattice."""
    import torch

    from clr3d_core.field.config import FieldConfig
    from clr3d_core.field.grid import GridGeometry
    from clr3d_core.field.model import make_field
    from clr3d_core.grounding.superpoints import field_superpoints, node_colours

    geo = GridGeometry((0.0, 0.0, 0.0), 0.04, (16, 10, 10))
    fld = make_field(geo, FieldConfig(colour_mode="rgb"))
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in geo.shape], indexing="ij"),
                   -1).reshape(-1, 3)
    inside = ((ijk >= [2, 2, 2]) & (ijk <= [13, 7, 7])).all(1)
    blue = ijk[:, 0] >= 8
    with torch.no_grad():
        fld.density[:, 0] = torch.from_numpy(np.where(inside, 5.0, -10.0)).float()
        rgb = np.where(blue[:, None], [-2.0, -2.0, 2.0], [2.0, -2.0, -2.0])  # sigmoid logits
        fld.colour[:] = torch.from_numpy(rgb).float()
    rows = np.flatnonzero(inside)
    colours = node_colours(fld, rows)
    assert np.allclose(colours[blue[rows]], [0.119, 0.119, 0.881], atol=1e-3)
    sp = field_superpoints(fld, rows, None, SuperpointConfig())
    for s in range(sp.count):
        assert len(np.unique(blue[rows][sp.segment == s])) == 1
    for half in (blue[rows], ~blue[rows]):  # each half is (mostly) one segment
        assert np.bincount(sp.segment[half]).max() > 0.5 * half.sum()
    # geometry alone (colour off) cannot tell the two halves of one box apart
    grey = field_superpoints(fld, rows, None, SuperpointConfig(colour_weight=0.0, scale=5.0))
    assert grey.count < sp.count and any(
        len(np.unique(blue[rows][grey.segment == s])) == 2 for s in range(grey.count))


def test_grounder_on_shared_rows_equals_the_direct_path():
    from features_text_model import HashTextEncoder

    enc = HashTextEncoder()
    vocab = ["cup", "bowl", "vase", "wall"]
    base = enc.encode(vocab) + 0.1 * np.random.default_rng(3).normal(size=(4, enc.encode(
        ["cup"]).shape[1]))
    feats = base[np.random.default_rng(4).integers(0, 4, 200)].astype(np.float32)
    g = Grounder(feats, enc.encode, vocab)
    assert g._inverse is not None and len(g._rep) == 4
    for word in ("cup", "wall", "mug"):
        s = g.ground(word)
        np.testing.assert_allclose(s.probability, g.probability(word, feats), atol=1e-5)
        assert s.selected.shape == (200,) and s.score.shape == (200,)
    np.testing.assert_array_equal(g.label_voxels(), (feats @ g.text.T).argmax(1))


def test_bench_boundary_voxels_are_those_next_to_another_label():
    from clr3d_core.eval.ground_bench import _boundary

    pts = np.stack([np.arange(10) * 0.04, np.zeros(10), np.zeros(10)], 1)
    truth = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, -1])
    # only voxels 4 and 5 have a voxel of the other label within 1.8 voxels (3 and 6 are two
    # voxels away); the unlabelled voxel 9 makes nobody a boundary voxel
    assert np.flatnonzero(_boundary(pts, truth, 0.04)).tolist() == [4, 5]


def test_feature_term_separates_same_coloured_objects_of_different_labels():
    ijk, colours, labels = _two_boxes()
    grey = np.full_like(colours, 0.5)
    votes = np.eye(2)[labels]  # fused one-hot votes: label 0 in one box, 1 in the other
    edges = lattice_edges(ijk)
    for weight, parts in ((0.0, 1), (1.0, 2)):
        cfg = SuperpointConfig(feature_weight=weight)
        w = edge_weights(edges, grey, None, votes, cfg)
        assert felzenszwalb(len(ijk), edges, w, cfg.scale).count == parts
