"""The images-only layout: a folder of photos and nothing else.

Frames have no pose (``c2w=None``, pose source "none"); poses can be estimated later with
pycolmap (structure from motion). Intrinsics are guessed from the size of the first image the way
COLMAP seeds its own estimate, ``fx = fy = 1.2 * max(W, H)`` with the principal point at the image
centre, unless ``scene.json`` states ``"intrinsics"``; the guess is reported in the notes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..errors import SceneError
from .ground_truth import SceneSettings, settings_intrinsics
from .images import image_size
from .parsed import ParsedLayout
from .paths import relative_posix
from .structures import Frame, Intrinsics

GUESSED_FOCAL_FACTOR = 1.2
"""Focal length guess in units of the larger image side (COLMAP's default prior)."""


def guessed_intrinsics(width: int, height: int) -> Intrinsics:
    """Intrinsics guessed from the image size alone."""
    f = GUESSED_FOCAL_FACTOR * max(width, height)
    return Intrinsics(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width,
                      height=height)


def read_images_only(images: Sequence[Path], root: Path, settings: SceneSettings,
                     settings_path: Path) -> ParsedLayout:
    """Unposed frames of ``images`` (sorted by file name)."""
    images = sorted(images, key=lambda p: p.name)
    if not images:
        raise SceneError("no images found", root)
    w, h = image_size(images[0])
    k = settings_intrinsics(settings, settings_path, w, h)
    notes = ()
    if k is None:
        k = guessed_intrinsics(w, h)
        notes = (f"intrinsics guessed from the image size (fx = fy = {k.fx:g} px); poses are not "
                 f"known yet (estimate them with pycolmap)",)
    frames = tuple(Frame(index=i, name=relative_posix(p, root), image_path=p, intrinsics=k)
                   for i, p in enumerate(images))
    return ParsedLayout(frames=frames, pose_source="none", up_axis="z", metric=False, notes=notes)
