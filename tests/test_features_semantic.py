"""The extractor registry and the ``semantic`` extractor (ground-truth label embeddings)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clr3d_core.errors import InputError, SceneError
from clr3d_core.features.extractors import (extractor_docs, extractor_names, get_extractor,
                                            output_size)
from clr3d_core.scene import load_scene
from clr3d_core.scene.images import load_image

from features_text_model import HashTextEncoder


def test_registry_lists_documented_extractors():
    assert extractor_names()[:3] == ["lseg", "semantic", "openclip"]
    assert all(len(doc) > 20 for doc in extractor_docs().values())
    with pytest.raises(InputError, match="known: lseg, semantic, openclip"):
        get_extractor("clip-large")
    with pytest.raises(InputError, match="bad options"):
        get_extractor("semantic", colour="red")


def test_semantic_features_are_the_label_embedding(tiny_scene):
    root = tiny_scene(n=2, size=32)
    (root / "semantic.json").write_text(json.dumps({"7": "chair"}))
    scene = load_scene(root)
    text = HashTextEncoder()
    ext = get_extractor("semantic", stride=1, text_encoder=text)
    assert ext.dim == 384 and ext.needs_ground_truth
    frame = scene.frames[0]
    feats = ext.extract(load_image(frame), frame, scene)
    assert feats.shape == (32, 32, 384) and feats.dtype == np.float32
    chair = ext.text_embeddings(["chair"])[0]
    np.testing.assert_allclose(feats[10, 10], chair, atol=1e-6)   # inside the id-7 square
    np.testing.assert_array_equal(feats[0, 0], 0.0)               # id 0: no label
    inside = feats[8:16, 8:16].reshape(-1, 384)
    np.testing.assert_allclose(np.linalg.norm(inside, axis=1), 1.0, atol=1e-5)
    # a label never trained on still scores through its text: chair pixels are chair-most
    scores = feats[10, 10] @ ext.text_embeddings(["chair", "table", "wall"]).T
    assert scores.argmax() == 0


def test_semantic_stride_samples_cell_centres(tiny_scene):
    root = tiny_scene(n=1, size=32)
    scene = load_scene(root)
    ext = get_extractor("semantic", stride=3, labels={7: "bed"}, text_encoder=HashTextEncoder())
    frame = scene.frames[0]
    feats = ext.extract(load_image(frame), frame, None)
    assert feats.shape == (*output_size(32, 32, 3), 384) == (11, 11, 384)
    ids = np.zeros((32, 32), int)
    ids[8:16, 8:16] = 7
    centres = ids[1::3, 1::3]
    np.testing.assert_array_equal(np.linalg.norm(feats, axis=2) > 0.5, centres == 7)


def test_semantic_needs_masks_and_labels(tiny_scene):
    root = tiny_scene(n=1, size=32, semantic=False)
    scene = load_scene(root)
    ext = get_extractor("semantic", text_encoder=HashTextEncoder())
    image = load_image(scene.frames[0])
    with pytest.raises(SceneError, match="semantic images"):
        ext.extract(image, scene.frames[0], scene)
    with pytest.raises(InputError, match="needs the frame"):
        ext.extract(image)
    with pytest.raises(InputError, match="uint8"):
        ext.extract(image.astype(np.float32), scene.frames[0], scene)
    with pytest.raises(InputError, match="stride"):
        get_extractor("semantic", stride=0)
    root2 = tiny_scene(n=1, size=32, name="nolabels")
    scene2 = load_scene(root2)
    with pytest.raises(SceneError, match="labels"):
        ext.extract(load_image(scene2.frames[0]), scene2.frames[0], scene2)


def test_synonym_top1_counts_right_and_wrong_categories():
    from clr3d_core.features.synonyms import SYNONYMS, synonym_pairs, synonym_top1

    assert len(synonym_pairs()) >= 15 and all(SYNONYMS.values())
    text = HashTextEncoder()
    vocab = ["sofa", "tv", "bed", "wall"]
    # the sofa's pixels look like "couch"; the tv's look like a bed
    feats = {"sofa": text.encode(["couch"])[0], "tv": text.encode(["bed"])[0]}
    r = synonym_top1(feats, vocab, text.encode)
    assert r["pairs"] == 2 and r["top1"] == 0.5
    by = {x["label"]: x for x in r["results"]}
    assert by["sofa"]["top1"] and not by["tv"]["top1"] and by["tv"]["best"] == "bed"
