"""The ``openclip`` extractor: a tiny random CLIP ViT saved to disk, loaded back and run."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.features.extractors import get_extractor
from clr3d_core.features.openclip import (ClipShapes, ClipTokenizer, bytes_to_unicode,
                                          init_clip_state_dict, shapes_of)

SHAPES = ClipShapes(embed_dim=24, image_size=32, patch_size=8, vision_width=64, vision_layers=2,
                    vision_heads=2, context_length=12, vocab_size=0, text_width=64,
                    text_layers=2, text_heads=2)
MERGES = ["c h", "a i", "ai r</w>", "ch air</w>", "t a", "b l", "ta bl", "tabl e</w>", "l a",
          "m p</w>", "la mp</w>"]


@pytest.fixture
def clip_files(tmp_path):
    import dataclasses

    import torch

    bpe = tmp_path / "merges.txt"
    bpe.write_text("#version: 0.2\n" + "\n".join(MERGES) + "\n")
    shapes = dataclasses.replace(SHAPES, vocab_size=512 + len(MERGES) + 2)
    ckpt = tmp_path / "tiny_clip.pt"
    torch.save({"state_dict": {f"module.{k}": v for k, v in
                               init_clip_state_dict(shapes, seed=3).items()}}, ckpt)
    return ckpt, bpe, shapes


def test_tokenizer_applies_merges_in_rank_order(tmp_path):
    bpe = tmp_path / "m.txt"
    bpe.write_text("\n".join(MERGES))
    tok = ClipTokenizer(bpe)
    assert tok.vocab_size == 512 + len(MERGES) + 2
    ids = tok.encode("Chair")
    assert [k for k, v in tok.encoder.items() if v in ids] == ["chair</w>"]
    assert tok._bpe("table") == ["table</w>"] and tok._bpe("tab") == ["ta", "b</w>"]
    assert len(tok.encode("lamp, table")) == 3
    assert len(bytes_to_unicode()) == 256 and len(set(bytes_to_unicode().values())) == 256
    t = tok.tokenize(["chair", "a very long phrase that will not fit"], 6)
    assert t.shape == (2, 6) and t[0, 0] == tok.sot and t[0, 2] == tok.eot and t[0, 3] == 0
    assert t[1, -1] == tok.eot


def test_tiny_clip_round_trip(clip_files):
    ckpt, bpe, shapes = clip_files
    ext = get_extractor("openclip", checkpoint=ckpt, bpe=bpe, vision_heads=2, text_heads=2)
    assert ext.shapes == shapes and ext.dim == 24
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (40, 56, 3), dtype=np.uint8)
    feats = ext.extract(img)
    assert feats.shape == (4, 4, 24) and feats.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(feats, axis=2), 1.0, atol=1e-5)
    assert not np.allclose(feats[0, 0], feats[3, 3])        # patches differ: a dense map
    np.testing.assert_allclose(ext.extract(img), feats)     # deterministic
    other = ext.extract(rng.integers(0, 256, (40, 56, 3), dtype=np.uint8))
    assert not np.allclose(other, feats)
    text = ext.text_embeddings(["chair", "table", "chair"])
    assert text.shape == (3, 24)
    np.testing.assert_allclose(np.linalg.norm(text, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(text[0], text[2], atol=1e-6)
    assert not np.allclose(text[0], text[1])
    assert (feats.reshape(-1, 24) @ text.T).shape == (16, 3)


def test_clip_refuses_bad_inputs(clip_files, tmp_path):
    import torch

    ckpt, bpe, _ = clip_files
    with pytest.raises(InputError, match="not found"):
        get_extractor("openclip", checkpoint=tmp_path / "missing.pt")
    ext = get_extractor("openclip", checkpoint=ckpt, vision_heads=2, text_heads=2)
    with pytest.raises(InputError, match="BPE"):
        ext.text_embeddings(["chair"])
    short = tmp_path / "short.txt"
    short.write_text("c h\n")
    ext2 = get_extractor("openclip", checkpoint=ckpt, bpe=short, vision_heads=2, text_heads=2)
    with pytest.raises(InputError, match="tokens"):
        ext2.text_embeddings(["chair"])
    partial = tmp_path / "partial.pt"
    torch.save({"visual.conv1.weight": torch.zeros(8, 3, 4, 4)}, partial)
    with pytest.raises(InputError, match="not a CLIP ViT"):
        get_extractor("openclip", checkpoint=partial)
    with pytest.raises(InputError, match="activation"):
        get_extractor("openclip", checkpoint=ckpt, activation="relu")
    sd = init_clip_state_dict(SHAPES.__class__(**{**SHAPES.__dict__, "vocab_size": 530}))
    assert shapes_of(sd).vision_heads == 1  # width 64 -> 64 // 64 heads by CLIP's rule
