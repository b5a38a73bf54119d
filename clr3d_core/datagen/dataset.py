"""Many generated scenes and their 7:1:2 train/val/test split by scene.

Layout of a dataset folder::

    dataset.json             what was asked for (level, base seed, views, size, agent and
                             shading settings, question generator version, scene count)
    scenes/<scene_id>/       one scene folder per scene (see :mod:`clr3d_core.datagen.writer`);
                             scene i uses seed ``seed + i``
    splits.json              {"train": [scene_id, ...], "val": [...], "test": [...]}
    questions.json           every scene's questions, answers balanced per template over the
                             dataset, each with its scene's split (when scenes have questions)
    questions_unseen.json    the same with the test split's concept words replaced by synonyms
                             never used in training (the "unseen concepts" split)

Every scene folder is written atomically, so a scene folder that exists is complete: running the
same dataset again skips the scenes already there (resume after an interruption) and adds
scenes when ``scenes`` grew; a kept scene whose questions came from another version of the
question generator (its ``generator.json``) gets its questions rewritten from its ground truth
before they are merged, and one whose ``scene.json`` predates the objects' ``seen`` gets it.
A folder made with other settings is refused (``--force`` regenerates).
The split is a seeded shuffle of the scene ids, then cut 7:1:2.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Sequence
from typing import Any


from .. import storage
from ..errors import InputError, OutputExistsError
from ..jobs import CancelToken, Progress, check, report
from .generate import GenerateConfig
from .splits import split_scenes

log = logging.getLogger(__name__)

"""Fractions of scenes in train, val and test (the benchmark's 7:1:2)."""

_FORMAT = "clr3d-dataset"


@dataclass(frozen=True)
class DatasetConfig:
    """A dataset of generated scenes."""

    scenes: int = field(default=10, metadata={"help": "number of scenes"})
    scene: GenerateConfig = field(
        default=GenerateConfig(),
        metadata={"help": "the scene settings; scene i uses seed scene.seed + i"})

    def __post_init__(self) -> None:
        if self.scenes < 1:
            raise InputError(f"scenes must be at least 1, not {self.scenes}")

    def scene_config(self, i: int) -> GenerateConfig:
        return dataclasses.replace(self.scene, seed=self.scene.seed + i)

    def manifest(self) -> dict[str, Any]:
        """``dataset.json``: the scene settings (:meth:`GenerateConfig.record`, base seed) and
        the scene count."""
        return {"format": _FORMAT, "version": 1, **self.scene.record(), "scenes": self.scenes}


@dataclass(frozen=True)
class DatasetResult:
    path: Path
    scene_ids: tuple[str, ...]
    generated: int
    skipped: int
    frames: int
    splits: dict[str, list[str]]
    seconds: float
    questions: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"path": str(self.path), "scenes": len(self.scene_ids),
                "generated": self.generated, "skipped": self.skipped, "frames": self.frames,
                "splits": {k: len(v) for k, v in self.splits.items()},
                "seconds": round(self.seconds, 3), "questions": self.questions}


_UNRECORDED = ("agent", "shading")
"""Manifest keys that older ``dataset.json`` files lack; a missing one is taken as unchanged."""


def _same_dataset(old: Any, manifest: dict[str, Any], path: Path) -> list[str]:
    """Names of the settings in which ``old`` (a read ``dataset.json``) differs from
    ``manifest``; the scene count and the question generator version may differ."""
    if not isinstance(old, dict):
        return ["format"]
    differ = []
    for k, v in manifest.items():
        if k in ("scenes", "questions"):
            continue
        if k not in old and k in _UNRECORDED:
            log.warning("%s does not record the %s settings; taking them as unchanged", path, k)
        elif old.get(k) != v:
            differ.append(k)
    return differ


def _check_out(out: Path, manifest: dict[str, Any], overwrite: bool) -> bool:
    """Whether ``out`` holds an earlier run of this dataset (to resume); refuse anything else."""
    if out.exists() and not out.is_dir():
        raise OutputExistsError("is a file, not a dataset folder", out)
    if not out.exists() or not any(out.iterdir()):
        return False
    path = out / "dataset.json"
    differ = ["dataset.json"]
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            old = None
        differ = _same_dataset(old, manifest, path)
        if not differ:
            return True
    if overwrite:
        return False
    raise OutputExistsError(f"already exists and is not this dataset ({', '.join(differ)} "
                            "differ; use --force to regenerate its scenes)", out)


def _refresh_scene(folder: Path, cfg: GenerateConfig) -> bool:
    """Bring a kept scene up to date: a ``scene.json`` made before objects recorded how much
    the capture ``seen`` of them gets it, counted on the folder's semantic frames; with
    ``cfg.questions``, its ``questions.json`` is rewritten from its ground truth unless its
    ``generator.json`` says the current question generator made it. True if the questions
    were rewritten."""
    from ..scene.folder import QUESTIONS_JSON, SCENE_JSON
    from ..scene.ground_truth import read_ground_truth, write_ground_truth
    from .generate import GENERATOR_JSON
    from .questions import QUESTIONS_VERSION, QuestionConfig, generate_questions, write_questions

    gt = read_ground_truth(folder / SCENE_JSON, folder)
    if any(o.seen is None for o in gt.objects):
        gt = _count_pixels(folder, gt)
        write_ground_truth(folder / SCENE_JSON, gt)
    if not cfg.questions:
        return False
    record_path = folder / GENERATOR_JSON
    try:
        record = json.loads(record_path.read_text())
    except (OSError, ValueError):
        record = None
    if not isinstance(record, dict):  # made before scenes recorded their settings
        record = {**cfg.record(), "questions": None}
    if record.get("questions") == QUESTIONS_VERSION and (folder / QUESTIONS_JSON).is_file():
        return False
    write_questions(folder / QUESTIONS_JSON, generate_questions(gt, cfg.seed, QuestionConfig()),
                    overwrite=True)
    storage.write_json(record_path, {**record, "questions": QUESTIONS_VERSION})
    return True


def _frame_count(scene: Path) -> int:
    try:
        return len(json.loads((scene / "transforms.json").read_text())["frames"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


SPLITS_JSON = "splits.json"


def read_splits(dataset: str | Path) -> dict[str, list]:
    """Split name -> scene ids of a dataset folder's ``splits.json``; InputError naming the file
    when it is missing or malformed."""
    root = Path(dataset)
    path = root / SPLITS_JSON
    if not path.is_file():
        raise InputError("not a dataset folder: no splits.json (make one with 'clr3d dataset')",
                         root)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"unreadable splits file ({exc})", path) from exc
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        raise InputError("splits.json must map split names to lists of scene ids", path)
    return data


def dataset_scene_dirs(dataset: str | Path, splits: Sequence[str]) -> list[Path]:
    """Scene folders of ``splits`` of a dataset (in the order of ``splits.json``).

    Scene ids are joined to ``DATASET/scenes`` lexically (a scene folder may be a symbolic link
    to a scene elsewhere). Raises InputError naming ``splits.json`` if it is missing or
    malformed (:func:`read_splits`), a split is unknown, or a scene id would leave
    ``DATASET/scenes``.
    """
    root = Path(dataset)
    path = root / SPLITS_JSON
    data = read_splits(root)
    scenes_root = Path(os.path.normpath(root.absolute() / "scenes"))
    out = []
    for split in splits:
        if split not in data:
            raise InputError(f"no split {split!r}; the file has {sorted(data)}", path)
        for sid in data[split]:
            scene = Path(os.path.normpath(scenes_root / str(sid)))
            if scene.parent != scenes_root:
                raise InputError(f"scene id {sid!r} leaves the dataset's scenes folder", path)
            out.append(scene)
    return out


def refuse_held_out(datasets: Sequence[str | Path], held_out: Sequence[str | Path],
                    held_split: str, where: str, remedy: str) -> None:
    """Raise InputError naming the dataset of ``datasets`` that holds a scene of ``held_split``
    of a ``held_out`` dataset (training on a held-out scene would void its scores); ``where``
    names the held-out datasets and ``remedy`` what to do, in the message."""
    held = {p.name for ds in held_out if held_split in read_splits(ds)
            for p in dataset_scene_dirs(ds, (held_split,))}
    for ds in datasets:
        clash = sorted(held & {p.name for p in dataset_scene_dirs(ds, tuple(read_splits(ds)))})
        if clash:
            raise InputError(f"scenes {', '.join(clash[:5])} are held out ({held_split!r} split "
                             f"of {where}); {remedy}", Path(ds))


def _merge_questions(out: Path, scene_ids: list[str], splits: dict[str, list[str]],
                     seed: int) -> int:
    """Write the dataset's questions.json and questions_unseen.json; returns the count."""
    from ..scene.folder import QUESTIONS_JSON
    from .questions import (assign_splits, balance_answers, log_answer_entropy, read_questions,
                            unseen_concepts, write_questions)

    questions = []
    for scene_id in scene_ids:
        path = out / "scenes" / scene_id / QUESTIONS_JSON
        if path.is_file():
            questions += read_questions(path)
        else:
            log.warning("scene %s has no %s", scene_id, QUESTIONS_JSON)
    questions = assign_splits(balance_answers(questions, seed), splits)
    log_answer_entropy(questions)
    write_questions(out / QUESTIONS_JSON, questions, overwrite=True)
    write_questions(out / "questions_unseen.json", unseen_concepts(questions), overwrite=True)
    return len(questions)


def _count_pixels(folder: Path, gt):
    """``gt`` with how much of each object the scene folder's semantic frames show (``seen``)."""
    import numpy as np

    from ..scene import images, load_scene
    from .generate import add_pixel_counts, id_count, with_pixel_counts

    counts = np.zeros(id_count(gt), np.int64)
    frames = load_scene(folder).frames
    for frame in frames:
        add_pixel_counts(counts, images.load_semantic(frame))
    k = frames[0].intrinsics
    return with_pixel_counts(gt, counts, k.width * k.height)


def generate_dataset(cfg: DatasetConfig, out: str | Path, progress: Progress | None = None,
                     cancel: CancelToken | None = None, *, overwrite: bool = False,
                     ) -> DatasetResult:
    """Generate ``cfg.scenes`` scenes under ``out/scenes`` and write ``out/splits.json``.

    ``progress(done, total, scene_id)`` counts scenes. A folder that holds an earlier run of the
    same dataset is resumed (complete scenes are skipped); any other non-empty ``out`` is refused
    unless ``overwrite``, which regenerates every scene.
    """
    from .config import HouseConfig
    from .generate import generate_scene

    t0 = time.perf_counter()
    out = Path(out).absolute()
    manifest = cfg.manifest()
    resume = _check_out(out, manifest, overwrite)
    storage.write_json(out / "dataset.json", manifest)
    ids, generated, skipped, frames, refreshed = [], 0, 0, 0, 0
    for i in range(cfg.scenes):
        check(cancel)
        scfg = cfg.scene_config(i)
        scene_id = HouseConfig(level=scfg.level, seed=scfg.seed).scene_id
        folder = out / "scenes" / scene_id
        report(progress, i, cfg.scenes, scene_id)
        if resume and folder.is_dir() and any(folder.iterdir()) and not overwrite:
            skipped += 1
            frames += _frame_count(folder)
            log.info("scene %s exists, skipped", scene_id)
            refreshed += _refresh_scene(folder, scfg)
        else:
            result = generate_scene(scfg, folder, cancel=cancel, overwrite=overwrite)
            generated += 1
            frames += result.frames
        ids.append(scene_id)
    report(progress, cfg.scenes, cfg.scenes)
    if refreshed:
        log.info("rewrote the questions of %d kept scenes (made by another question generator)",
                 refreshed)
    splits = split_scenes(ids, cfg.scene.seed)
    storage.write_json(out / SPLITS_JSON, splits)
    n_questions = _merge_questions(out, ids, splits, cfg.scene.seed) if cfg.scene.questions else 0
    return DatasetResult(path=out, scene_ids=tuple(ids), generated=generated, skipped=skipped,
                         frames=frames, splits=splits, seconds=time.perf_counter() - t0,
                         questions=n_questions)
