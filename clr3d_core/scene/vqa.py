"""The 3DMV-VQA per-view layout (the official 3D-CLR data): ``N.png``, ``N.json``, ``N_depth.npy``.

Each ``N.json`` holds ``{"pose": 4x4 camera-to-world, "rotation": [w, x, y, z],
"translation": [x, y, z]}`` in Habitat's conventions; ``pose`` is used, ``rotation`` and
``translation`` only when ``pose`` is absent. ``N_depth.npy`` is (H, W) float depth in metres.

Conversion to the CLR3D conventions (see :mod:`clr3d_core.scene.structures`):

* Habitat cameras use OpenGL axes (looking down -z, +y up): ``c2w_cv = c2w_gl @ diag(1, -1, -1, 1)``.
* Habitat's world is y-up: :func:`clr3d_core.scene.folder.load_scene` rotates it to z-up,
  ``(x, y, z) -> (x, -z, y)``, unless ``scene.json`` says ``"up_axis": "z"``.
* Units are metres (metric).
* Intrinsics: a 90 degree horizontal field of view, so ``fx = fy = W / 2``, principal point at
  the image centre ``((W - 1) / 2, (H - 1) / 2)``, with W x H the size of the first image
  (512 x 512 in the official data), unless ``scene.json`` states ``"intrinsics"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .ground_truth import SceneSettings, settings_intrinsics
from .images import image_size
from .jsonfile import as_array, expect_dict, read_json
from .parsed import ParsedLayout
from .paths import relative_posix
from .poses import GL_TO_CV, quaternion_to_matrix, validate_pose
from .structures import Frame, Intrinsics

HFOV_DEG = 90.0
"""Horizontal field of view of the 3DMV-VQA renders."""


@dataclass(frozen=True)
class ViewFiles:
    """The files of one view: ``N.png``, ``N.json`` and optionally ``N_depth.npy``."""

    number: int
    image: Path
    meta: Path
    depth: Path | None = None


def _pose(meta: Path, index: int) -> np.ndarray:
    data = expect_dict(read_json(meta), meta)
    if "pose" in data:
        try:
            m = np.asarray(data["pose"], dtype=np.float64)
        except (TypeError, ValueError):
            raise SceneError("pose must be a 4x4 array of numbers", meta) from None
    elif "rotation" in data and "translation" in data:
        q = as_array(data["rotation"], (4,), meta, "rotation")
        t = as_array(data["translation"], (3,), meta, "translation")
        try:
            R = quaternion_to_matrix(q)
        except ValueError as exc:
            raise SceneError(f"frame {index}: rotation: {exc}", meta) from None
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = R, t
    else:
        raise SceneError('needs "pose" (4x4 camera-to-world) or "rotation" and "translation"',
                         meta)
    return validate_pose(m, f"frame {index}", meta) @ GL_TO_CV


def default_intrinsics(width: int, height: int) -> Intrinsics:
    """90 degree horizontal field of view (``fx = W / 2 / tan(45 deg) = W / 2``), square pixels,
    centred principal point."""
    f = 0.5 * width  # tan(HFOV_DEG / 2) == 1 exactly
    return Intrinsics(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width,
                      height=height)


def read_vqa(views: Sequence[ViewFiles], root: Path, settings: SceneSettings,
             settings_path: Path) -> ParsedLayout:
    """Frames of the per-view files ``views`` (sorted by view number here)."""
    views = sorted(views, key=lambda v: v.number)
    if not views:
        raise SceneError("no N.png + N.json views found", root)
    w, h = image_size(views[0].image)
    k = settings_intrinsics(settings, settings_path, w, h)
    notes = ()
    if k is None:
        k = default_intrinsics(w, h)
        notes = (f"intrinsics assumed: {HFOV_DEG:.0f} degree field of view (fx = {k.fx:g} px); "
                 f'state "intrinsics" in scene.json if the views differ',)
    frames = tuple(
        Frame(index=i, name=relative_posix(v.image, root), image_path=v.image, intrinsics=k,
              c2w=_pose(v.meta, i), depth_path=v.depth)
        for i, v in enumerate(views))
    return ParsedLayout(frames=frames, pose_source="3DMV-VQA N.json", up_axis="y", metric=True,
                        notes=notes)
