"""What a layout parser hands to :func:`clr3d_core.scene.folder.load_scene`."""

from __future__ import annotations

from dataclasses import dataclass

from .structures import Frame


@dataclass(frozen=True)
class ParsedLayout:
    """Frames of one layout before the folder-wide settings of ``scene.json`` are applied.

    frames : poses already in OpenCV camera axes, but still in the source world (``up_axis``,
        source units).
    pose_source : where poses came from, in words.
    up_axis : the up axis of the source world when ``scene.json`` does not say ("z" or "y").
    metric : whether source units are metres when ``scene.json`` gives no ``metric_scale``.
    notes : things the user should know (guessed intrinsics, skipped images), shown by ``info``.
    """

    frames: tuple[Frame, ...]
    pose_source: str
    up_axis: str = "z"
    metric: bool = False
    notes: tuple[str, ...] = ()
