"""Frames with per-pixel labels from generated datasets: what the pixel encoder trains and is
scored on.

A dataset folder is what ``clr3d dataset`` writes: ``DATASET/scenes/<scene_id>/`` scene folders
(with ``semantic/`` instance-id images and ``semantic.json``) and ``DATASET/splits.json``
(``{"train": [scene_id, ...], "val": [...], "test": [...]}``). A pixel's label is the label of its
instance id in ``semantic.json``; instance id 0 (nothing) and ids without a label are *ignored*
(label index -1).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..datagen.dataset import dataset_scene_dirs
from ..errors import SceneError

log = logging.getLogger(__name__)

IGNORE = -1
"""Label index of pixels that carry no label."""


@dataclass(frozen=True)
class LabelledFrame:
    """One view with its labels.

    image : (H, W, 3) uint8 RGB.
    instances : (H, W) int32 instance ids (0 = none).
    labels : instance id -> label of the frame's scene.
    focal : the camera's focal length fx, pixels (None when unknown).
    """

    scene_id: str
    name: str
    image: np.ndarray
    instances: np.ndarray
    labels: dict[int, str]
    focal: float | None = None

    def label_index(self, vocabulary: Sequence[str]) -> np.ndarray:
        """(H, W) int64 index into ``vocabulary`` of each pixel's label, :data:`IGNORE` where the
        pixel has no label or its label is not in the vocabulary."""
        where = {w: i for i, w in enumerate(vocabulary)}
        top = int(max(self.labels, default=0))
        top = max(top, int(self.instances.max(initial=0)))
        lut = np.full(top + 1, IGNORE, np.int64)
        for iid, label in self.labels.items():
            if 0 < iid <= top and label in where:
                lut[iid] = where[label]
        return lut[np.clip(self.instances, 0, top)]


def scene_frames(scene_dir: str | Path, every: int = 1) -> list[LabelledFrame]:
    """Every ``every``-th frame of a scene folder with its instance ids and labels.

    Raises SceneError naming the folder when it has no semantic images or no labels.
    """
    from ..scene import load_scene
    from ..scene.images import load_image, load_semantic

    scene = load_scene(scene_dir, check_images=False)
    if not scene.has_semantic:
        raise SceneError("the scene has no semantic (instance id) images", scene.root)
    labels = dict(scene.labels) or (scene.ground_truth.labels() if scene.ground_truth else {})
    if not labels:
        raise SceneError("the scene has no instance labels (semantic.json)", scene.root)
    sid = scene.ground_truth.scene_id if scene.ground_truth else scene.root.name
    return [LabelledFrame(sid, f.name, load_image(f), load_semantic(f).astype(np.int32), labels,
                          float(f.intrinsics.fx))
            for f in scene.frames[::max(int(every), 1)]]


def dataset_frames(datasets: Sequence[str | Path], splits: Sequence[str],
                   every: int = 1) -> list[LabelledFrame]:
    """Frames of ``splits`` of every dataset folder in ``datasets`` (see :func:`scene_frames`)."""
    frames: list[LabelledFrame] = []
    for ds in datasets:
        scenes = dataset_scene_dirs(ds, splits)
        for scene in scenes:
            frames.extend(scene_frames(scene, every))
        log.info("%s: %d scenes of %s", ds, len(scenes), "/".join(splits))
    return frames


def vocabulary_of(frames: Sequence[LabelledFrame]) -> tuple[str, ...]:
    """Sorted labels that some pixel of ``frames`` carries."""
    seen: set[str] = set()
    for f in frames:
        for iid in np.unique(f.instances):
            label = f.labels.get(int(iid))
            if iid and label:
                seen.add(label)
    return tuple(sorted(seen))
