"""A tiny generated dataset for the batch tests: 3 single-room scenes, 6 views at 48x48 px.

The batch config fits one step on 15 cm voxels and prepares with the semantic masks, so that a
whole pass over a scene takes a few seconds on 2 cores.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from clr3d_core.batch import BatchConfig

TINY = BatchConfig(stage="all", iterations=1, voxel_size=0.15, features="semantic")


def generate(root: Path, scenes: int = 3) -> Path:
    """Generate the dataset into ``root`` (``root/scenes/single-room-0000i``)."""
    from clr3d_core.datagen.dataset import DatasetConfig, generate_dataset
    from clr3d_core.datagen.generate import GenerateConfig

    cfg = DatasetConfig(scenes=scenes, scene=GenerateConfig(views=6, width=48, height=48))
    generate_dataset(cfg, root)
    return root


def copy_dataset(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def scene_dirs(root: Path) -> list[Path]:
    return sorted((root / "scenes").iterdir())


def corrupt(scene: Path) -> Path:
    """Truncate the first image of ``scene`` (a broken download); returns the image."""
    frames = json.loads((scene / "transforms.json").read_text())["frames"]
    image = scene / frames[0]["file_path"]
    image.write_bytes(image.read_bytes()[:40])
    return image


def eval_rows(scene: Path, cfg: BatchConfig = TINY) -> list:
    """The cached answers of ``scene`` (rows of question, predicted, answer, family)."""
    from clr3d_core.batch.evaluation import eval_path

    path = eval_path(scene, cfg.features, cfg.method, cfg.parser)
    return json.loads(path.read_text())["rows"]


def field_arrays(scene: Path) -> dict[str, np.ndarray]:
    with np.load(scene / ".clr3d" / "field" / "field.npz", allow_pickle=False) as z:
        return {k: z[k] for k in ("density", "colour", "occupancy")}
