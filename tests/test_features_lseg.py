"""The ``lseg`` pixel encoder: forward shapes, LSeg loss, a 2-step training run on a tiny
generated dataset, weights round trip (weights_only), and the shipped weights' quality."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clr3d_core.errors import InputError, OutputExistsError
from clr3d_core.features.extractors import get_extractor
from clr3d_core.features.labelled_frames import (IGNORE, dataset_frames, dataset_scene_dirs,
                                                 vocabulary_of)
from clr3d_core.features.lseg import (PixelEncoder, PixelEncoderConfig, load_pixel_encoder,
                                      shipped_weights_path)
from clr3d_core.features.lseg_train import (TrainConfig, augmented_batch, frames_by_label,
                                            lseg_loss, pixel_loss, train_pixel_encoder)

from features_text_model import HashTextEncoder, shared_text_encoder

TINY = PixelEncoderConfig(widths=(8, 8, 16, 16, 16), decoder_width=16, blocks=(0, 1, 1, 2, 1),
                          dilations=(1, 1, 1, 2, 1))


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    """Three generated single-room scenes, 4 views of 48x48 (split 2 train / 1 test)."""
    from clr3d_core.datagen.dataset import DatasetConfig, generate_dataset
    from clr3d_core.datagen.generate import GenerateConfig

    out = tmp_path_factory.mktemp("lseg") / "data"
    scene = GenerateConfig(level="single-room", seed=500, views=4, width=48, height=48,
                           questions=False)
    generate_dataset(DatasetConfig(scenes=3, scene=scene), out)
    return out


def test_forward_shapes_and_unit_norm():
    import torch

    enc = PixelEncoder(TINY)
    y = enc.forward(torch.rand(2, 3, 50, 37))
    assert tuple(y.shape) == (2, 384, 13, 10)  # ceil(50 / 4), ceil(37 / 4)
    torch.testing.assert_close(y.norm(dim=1), torch.ones(2, 13, 10), atol=1e-4, rtol=0)
    img = np.random.default_rng(0).integers(0, 256, (40, 24, 3), dtype=np.uint8)
    assert enc.embed(img).shape == (10, 6, 384)
    full = enc.embed(img, out_hw=(40, 24))
    assert full.shape == (40, 24, 384) and full.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(full, axis=2), 1.0, atol=1e-4)
    with pytest.raises(InputError):
        enc.embed(img[..., :2])


def test_channels_last_module_matches_a_copy_with_standard_layout_weights():
    import copy

    import torch

    enc = PixelEncoder(TINY)
    convs = [m for m in enc.module.modules() if isinstance(m, torch.nn.Conv2d)]
    assert convs and all(c.weight.is_contiguous(memory_format=torch.channels_last)
                         for c in convs if c.kernel_size != (1, 1))
    nchw = copy.deepcopy(enc.module).to(memory_format=torch.contiguous_format)
    assert all(m.weight.is_contiguous() for m in nchw.modules()
               if isinstance(m, torch.nn.Conv2d))
    x = torch.rand(2, 3, 40, 36)
    with torch.no_grad():
        torch.testing.assert_close(enc.module(x), nchw(x), atol=1e-5, rtol=0)


def test_lseg_loss_prefers_the_right_text():
    import torch

    text = torch.nn.functional.normalize(torch.randn(3, 384), dim=1)
    labels = torch.tensor([[[0, 1], [2, IGNORE]]])
    right = text[labels.clamp_min(0)].permute(0, 3, 1, 2)          # each pixel = its label
    wrong = text[(labels.clamp_min(0) + 1) % 3].permute(0, 3, 1, 2)
    good, acc_good = lseg_loss(right, text, labels, 0.07)
    bad, acc_bad = lseg_loss(wrong, text, labels, 0.07)
    assert float(good) < 0.1 < float(bad) and acc_good == 1.0 and acc_bad == 0.0


def test_logits_equal_the_dot_product_of_the_embeddings():
    import torch

    torch.manual_seed(0)
    enc = PixelEncoder(TINY)
    with torch.no_grad():          # a head bias far from 0, so the |e|^2 terms all matter
        enc.module.head.bias.normal_(0.0, 0.5)
    enc.module.eval()
    x = torch.rand(2, 3, 40, 28)
    text = torch.nn.functional.normalize(torch.randn(5, 384), dim=1)
    with torch.no_grad():
        direct = torch.einsum("bdhw,kd->bkhw", enc.forward(x), text) / 0.07
        folded = enc.module.logits(x, text, 0.07)
    torch.testing.assert_close(folded, direct, atol=1e-3, rtol=1e-4)
    labels = torch.randint(0, 5, (2, 40, 28))
    a, _ = pixel_loss(folded, labels)
    b, _ = lseg_loss(enc.forward(x).detach(), text, labels, 0.07)
    assert abs(float(a) - float(b)) < 1e-3


def test_label_centred_crops_hold_their_label():
    from clr3d_core.features.labelled_frames import LabelledFrame

    rng = np.random.default_rng(3)
    frames, targets = [], []
    for i in range(4):
        inst = np.ones((40, 40), np.int32)                # label 0 ("wall") everywhere
        if i == 2:
            inst[30:32, 5:7] = 2                           # a 2x2 "cup" in one frame only
        frames.append(LabelledFrame("s", str(i), rng.integers(0, 256, (40, 40, 3), np.uint8),
                                    inst, {1: "wall", 2: "cup"}))
        targets.append(frames[-1].label_index(("wall", "cup")))
    holders = frames_by_label(targets, 2)
    assert holders[0].tolist() == [0, 1, 2, 3] and holders[1].tolist() == [2]
    _, y = augmented_batch(frames, targets, rng, 200, 16, object_crops=1.0, holders=holders)
    with_cup = (y == 1).flatten(1).any(1).float().mean()
    assert float(with_cup) > 0.4                           # half of the drawn labels are "cup"
    _, y = augmented_batch(frames, targets, rng, 200, 16, object_crops=0.0)
    assert float((y == 1).flatten(1).any(1).float().mean()) < 0.4
    with pytest.raises(InputError, match="object_crops"):
        TrainConfig(object_crops=1.5)


def test_augmented_batch_keeps_labels_aligned(tiny_dataset):
    frames = dataset_frames([tiny_dataset], ("train",))
    vocab = vocabulary_of(frames)
    targets = [f.label_index(vocab) for f in frames]
    assert all(((t >= 0) | (t == IGNORE)).all() and t.max() < len(vocab) for t in targets)
    x, y = augmented_batch(frames, targets, np.random.default_rng(0), 3, 32)
    assert tuple(x.shape) == (3, 3, 32, 32) and tuple(y.shape) == (3, 32, 32)
    assert float(x.min()) >= 0.0 and float(x.max()) <= 1.0
    assert set(np.unique(y.numpy())) <= set(range(len(vocab))) | {IGNORE}


def test_two_step_training_and_weights_round_trip(tiny_dataset, tmp_path):
    import torch

    cfg = TrainConfig(iterations=2, batch_size=2, crop=32, warmup=1, model=TINY, eval_every=2,
                      object_crops=0.5)
    result = train_pixel_encoder([tiny_dataset], cfg, text_encoder=HashTextEncoder())
    assert result.figures["iterations"] == 2 and result.figures["train_scenes"] == 2
    assert np.isfinite(result.figures["final_loss"])
    assert 0.0 <= result.scores.miou <= 1.0 and result.scores.frames >= 1
    path = tmp_path / "w.pt"
    result.encoder.save(path)
    with pytest.raises(OutputExistsError):
        result.encoder.save(path)
    state = torch.load(path, weights_only=True)
    assert all(isinstance(v, torch.Tensor) and v.is_contiguous() for v in state.values())
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["config"]["widths"] == list(TINY.widths)
    assert meta["config"]["blocks"] == [0, 1, 1, 2, 1]
    assert meta["config"]["dilations"] == [1, 1, 1, 2, 1]
    assert meta["vocabulary"] == list(result.encoder.vocabulary)
    assert meta["focal_px"] == 24.0   # 48 px views with a 90 degree field of view
    again = load_pixel_encoder(path)
    img = np.random.default_rng(1).integers(0, 256, (48, 48, 3), dtype=np.uint8)
    np.testing.assert_allclose(again.embed(img), result.encoder.embed(img), atol=1e-5)
    ext = get_extractor("lseg", weights=path, stride=2, text_encoder=HashTextEncoder())
    assert ext.dim == 384 and ext.extract(img).shape == (24, 24, 384)
    assert ext.text_embeddings(["cup", "bowl"]).shape == (2, 384)


def test_bad_weights_are_refused(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_pixel_encoder(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    bad.with_suffix(".json").write_text(json.dumps({"format": "clr3d-pixel-encoder",
                                                    "version": 1, "config": {}}))
    with pytest.raises(InputError, match="not a readable weights file"):
        load_pixel_encoder(bad)
    bad.with_suffix(".json").write_text(json.dumps({"format": "clr3d-pixel-encoder",
                                                    "version": 99, "config": {}}))
    with pytest.raises(InputError, match="version 99 is not supported"):
        load_pixel_encoder(bad)
    with pytest.raises(InputError, match="blocks"):
        PixelEncoderConfig(blocks=(0, 1, 1))


def test_dataset_split_refuses_escaping_ids(tmp_path):
    (tmp_path / "splits.json").write_text(json.dumps({"train": ["../../etc"]}))
    with pytest.raises(InputError, match="leaves"):
        dataset_scene_dirs(tmp_path, ("train",))
    with pytest.raises(InputError, match="no split"):
        dataset_scene_dirs(tmp_path, ("test",))


@pytest.mark.skipif(not shipped_weights_path().is_file(), reason="no shipped lseg weights")
def test_shipped_weights_segment_a_new_scene(tmp_path):
    """The shipped encoder on a scene generated now (a seed no training scene used)."""
    from clr3d_core.datagen.generate import GenerateConfig, generate_scene
    from clr3d_core.features.labelled_frames import scene_frames
    from clr3d_core.features.lseg_train import evaluate_pixel_encoder

    cfg = GenerateConfig(level="single-room", seed=9001, views=6, width=128, height=128,
                         questions=False)
    generate_scene(cfg, tmp_path / "scene")
    frames = scene_frames(tmp_path / "scene")
    enc = load_pixel_encoder()
    scores = evaluate_pixel_encoder(enc, frames, shared_text_encoder())
    assert scores.pixel_accuracy > MIN_PIXEL_ACCURACY
    assert scores.miou > MIN_MIOU


# Margins below what the shipped weights score on this scene (mIoU 0.659, pixel accuracy 0.935
# at their training focal length, 128 px; the weights they were fine-tuned from scored 0.623 /
# 0.931 at theirs and 0.587 / 0.922 with its 128 px views embedded as they are; the three before
# those 0.494 / 0.887, 0.482 / 0.880 and 0.333 / 0.868 as they are, randomly initialised ones
# 0.0 / 0.0): the weights of three and more generations ago fail it.
MIN_PIXEL_ACCURACY = 0.87
MIN_MIOU = 0.53


def test_cli_trains_scores_and_refuses_to_overwrite(tiny_dataset, tmp_path, monkeypatch, capsys):
    from clr3d_core.cli.main import main
    from clr3d_core.features import text

    monkeypatch.setattr(text, "_DEFAULT", shared_text_encoder())
    out = tmp_path / "enc.pt"
    args = ["train", "pixel-encoder", str(tiny_dataset), "--iterations", "1", "--batch-size",
            "2", "--crop", "32", "--eval-every", "4", "--out", str(out), "--json"]
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["iterations"] == 1 and out.is_file() and result["size_mb"] < 30
    assert main(args) == 2                       # exists: refused without --force
    assert "already exists" in capsys.readouterr().err
    assert main(args[:-3] + ["--out", str(tmp_path / "other.pt"), "--widths", "8,x"]) == 2
    assert "--widths" in capsys.readouterr().err
    assert main(["train", "score", str(tiny_dataset), "--weights", str(out), "--every", "2",
                 "--json"]) == 0
    scores = json.loads(capsys.readouterr().out)
    assert {"miou", "pixel_accuracy", "synonym_top1", "per_category"} <= set(scores)
    assert 0.0 <= scores["synonym_top1"] <= 1.0
