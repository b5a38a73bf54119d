"""The ``lseg`` encoder's input scale: images are resized to the focal length its weights were
trained at (``meta["focal_px"]``), so a capture's resolution does not change what it sees."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from clr3d_core.features.extractors import extractor_key, get_extractor
from clr3d_core.features.lseg import (WEIGHTS_ENV, PixelEncoder, PixelEncoderConfig,
                                      load_pixel_encoder, recorded_focal, shipped_weights_path)
from clr3d_core.scene.structures import Frame, Intrinsics

from features_text_model import HashTextEncoder, shared_text_encoder

TINY = PixelEncoderConfig(widths=(8, 8, 16, 16, 16), decoder_width=16)


def _frame(fx: float, width: int, height: int) -> Frame:
    k = Intrinsics(fx=fx, fy=fx, cx=width / 2 - 0.5, cy=height / 2 - 0.5, width=width,
                   height=height)
    return Frame(0, "f", Path("f.png"), k)


def test_input_scale_follows_the_recorded_focal_length():
    enc = PixelEncoder(TINY, meta={"focal_px": 80.0})
    assert enc.focal_px == 80.0
    assert enc.input_scale(128.0) == pytest.approx(0.625)
    assert enc.input_scale(48.0) == pytest.approx(80.0 / 48.0)
    assert enc.input_scale(80.5) == 1.0          # within SAME_SCALE: not resized
    assert enc.input_scale(None) == 1.0
    unrecorded = PixelEncoder(TINY)
    assert unrecorded.focal_px is None and unrecorded.input_scale(128.0) == 1.0


def test_embed_keeps_the_map_size_of_the_image_it_was_given():
    enc = PixelEncoder(TINY, meta={"focal_px": 40.0})
    img = np.random.default_rng(0).integers(0, 256, (48, 64, 3), np.uint8)
    plain, bigger, smaller = enc.embed(img), enc.embed(img, focal=20.0), enc.embed(img, focal=80.0)
    assert plain.shape == bigger.shape == smaller.shape == (12, 16, 384)
    np.testing.assert_allclose(np.linalg.norm(bigger, axis=-1), 1.0, atol=1e-4)
    assert not np.allclose(plain, bigger, atol=1e-3) and not np.allclose(plain, smaller, atol=1e-3)
    np.testing.assert_allclose(enc.embed(img, focal=40.0), plain, atol=1e-6)


def test_extractor_rescales_by_the_frame_and_caches_key_on_the_focal(tmp_path, monkeypatch):
    path = tmp_path / "w.pt"
    PixelEncoder(TINY, ("cup", "bowl"), {"focal_px": 40.0}).save(path)
    assert recorded_focal(path) == 40.0
    ext = get_extractor("lseg", weights=path, stride=2, text_encoder=HashTextEncoder())
    img = np.random.default_rng(1).integers(0, 256, (48, 64, 3), np.uint8)
    same = ext.extract(img, _frame(40.0, 64, 48))
    np.testing.assert_allclose(same, ext.extract(img), atol=1e-6)
    other = ext.extract(img, _frame(20.0, 64, 48))
    assert other.shape == same.shape == (24, 32, 384)
    assert not np.allclose(other, same, atol=1e-3)

    monkeypatch.setenv(WEIGHTS_ENV, str(path))
    key = extractor_key("lseg")
    assert key["focal_px"] == 40.0
    meta = json.loads(path.with_suffix(".json").read_text())
    path.with_suffix(".json").write_text(json.dumps({**meta, "focal_px": 64.0}))
    assert extractor_key("lseg")["focal_px"] == 64.0 != key["focal_px"]
    # the weights are named by their content: a copy (a fresh clone) keeps the key
    copy = tmp_path / "copy" / "w.pt"
    copy.parent.mkdir()
    copy.write_bytes(path.read_bytes())
    copy.with_suffix(".json").write_bytes(path.with_suffix(".json").read_bytes())
    os.utime(copy, ns=(10**9, 10**9))
    monkeypatch.setenv(WEIGHTS_ENV, str(copy))
    assert extractor_key("lseg") == {**key, "focal_px": 64.0}
    path.with_suffix(".json").write_text("{not json")
    assert recorded_focal(path) is None


@pytest.mark.skipif(not shipped_weights_path().is_file(), reason="no shipped lseg weights")
def test_views_at_either_resolution_are_segmented_at_the_training_scale(tmp_path):
    """Generated 128 px views and the same views shown at 256 px (twice the focal length):
    embedded at the training focal length they segment alike, and the ones whose focal length
    is not the training one segment better so than at their own size (where every object spans
    other pixels than it did in training)."""
    from dataclasses import replace

    from clr3d_core.datagen.generate import GenerateConfig, generate_scene
    from clr3d_core.features.labelled_frames import scene_frames, vocabulary_of
    from clr3d_core.features.lseg_train import frame_embedder
    from clr3d_core.features.segmentation_scores import score_frames

    generate_scene(GenerateConfig(level="single-room", seed=9002, views=6, width=128, height=128,
                                  questions=False), tmp_path / "scene")
    frames = scene_frames(tmp_path / "scene")
    double = [replace(f, image=np.repeat(np.repeat(f.image, 2, 0), 2, 1),
                      instances=np.repeat(np.repeat(f.instances, 2, 0), 2, 1), focal=2 * f.focal)
              for f in frames]
    enc = load_pixel_encoder()
    vocab = tuple(sorted(set(enc.vocabulary) | set(vocabulary_of(frames))))
    text = np.asarray(shared_text_encoder().encode(list(vocab)), np.float32)
    at_128 = score_frames(frame_embedder(enc), text, vocab, frames).miou
    at_256 = score_frames(frame_embedder(enc), text, vocab, double).miou
    assert at_256 == pytest.approx(at_128, abs=0.03)
    other = min((frames, double), key=lambda fs: -abs(np.log(fs[0].focal / enc.focal_px)))
    scaled = at_128 if other is frames else at_256
    native = score_frames(lambda f: enc.embed(f.image), text, vocab, other).miou
    assert scaled > native + 0.03, (scaled, native)
    # written with weights trained at 128 px (focal 128): 0.887 at 128 px, 0.874 at 256 px,
    # 0.619 with the 128 px views as they are; the weights before them (focal 80) gave 0.860,
    # 0.859, and 0.813 with the 256 px views as they are


def test_training_focal_is_the_median_and_unknown_when_a_frame_lacks_one():
    from clr3d_core.features.labelled_frames import LabelledFrame
    from clr3d_core.features.lseg_train import training_focal

    def frame(focal):
        return LabelledFrame("s", "f", np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.int32),
                             {}, focal)

    assert training_focal([frame(80.0), frame(48.0), frame(128.0)]) == 80.0
    assert training_focal([frame(80.0), frame(None)]) is None
    assert training_focal([]) is None


def test_the_extractor_says_once_that_it_resizes(tmp_path, caplog):
    import logging

    path = tmp_path / "w.pt"
    PixelEncoder(TINY, ("cup",), {"focal_px": 40.0}).save(path)
    ext = get_extractor("lseg", weights=path, stride=2, text_encoder=HashTextEncoder())
    img = np.zeros((48, 64, 3), np.uint8)
    with caplog.at_level(logging.INFO, logger="clr3d_core.features.lseg"):
        for _ in range(3):
            ext.extract(img, _frame(20.0, 64, 48))
        ext.extract(img, _frame(40.0, 64, 48))
    said = [r.getMessage() for r in caplog.records if "resized" in r.getMessage()]
    assert said == ["lseg: frames with focal length 20.0 px are resized by 2.000 to the 40.0 px "
                    "the encoder was trained at"]
