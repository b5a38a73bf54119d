"""Training the ``lseg`` encoder on extra datasets in full (``--extra``): their frames are added,
and a dataset that holds a held-out scene of the main datasets is refused."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.features.labelled_frames import dataset_frames
from clr3d_core.features.lseg import PixelEncoderConfig
from clr3d_core.features.lseg_train import (TrainConfig, all_splits, extra_frames,
                                            train_pixel_encoder)

from features_text_model import HashTextEncoder

TINY = PixelEncoderConfig(widths=(8, 8, 16, 16, 16), decoder_width=16)


def _dataset(root, seed: int, scenes: int = 3):
    from clr3d_core.datagen.dataset import DatasetConfig, generate_dataset
    from clr3d_core.datagen.generate import GenerateConfig

    scene = GenerateConfig(level="single-room", seed=seed, views=3, width=40, height=40,
                           questions=False)
    generate_dataset(DatasetConfig(scenes=scenes, scene=scene), root)
    return root


@pytest.fixture(scope="module")
def two_datasets(tmp_path_factory):
    base = tmp_path_factory.mktemp("lseg_extra")
    return _dataset(base / "main", 700), _dataset(base / "extra", 800, scenes=2)


def test_extra_dataset_is_trained_on_in_full(two_datasets):
    main, extra = two_datasets
    frames = extra_frames([extra], [main], "test")
    every = dataset_frames([extra], all_splits(extra))
    assert len(frames) == len(every) == 2 * 3
    assert {f.scene_id for f in frames} == {f.scene_id for f in every}
    cfg = TrainConfig(iterations=1, batch_size=2, crop=32, warmup=1, model=TINY, eval_split="",
                      extra_datasets=(str(extra),))
    result = train_pixel_encoder([main], cfg, text_encoder=HashTextEncoder())
    train_main = dataset_frames([main], ("train",))
    assert result.figures["train_frames"] == len(train_main) + len(frames)
    assert result.figures["extra_datasets"] == [str(extra)]
    assert np.isfinite(result.figures["final_loss"])


def test_extra_dataset_holding_a_held_out_scene_is_refused(two_datasets):
    main, _ = two_datasets
    with pytest.raises(InputError, match="held out"):
        extra_frames([main], [main], "test")
    # without a held-out split nothing can clash
    assert len(extra_frames([main], [main], "")) == 3 * 3


def test_extra_needs_a_dataset_folder(tmp_path):
    with pytest.raises(InputError, match="splits.json"):
        all_splits(tmp_path)
