"""Typed containers for a loaded scene folder.

Conventions (written once, here; every loader converts to them):

* **World frame**: right-handed, **z up**, units are metres when ``SceneData.metric`` is true
  (otherwise the source's arbitrary units). Gravity points along -z; a floor is a plane z = const.
* **Cameras**: OpenCV camera-to-world 4x4 matrices ``c2w`` — camera x right, y down, z forward
  (the viewing direction). A world point ``X`` (3,) projects as ``K @ (R.T @ (X - t))`` with
  ``R = c2w[:3, :3]``, ``t = c2w[:3, 3]``. Pixel (0, 0) is the centre of the top-left pixel.
* **Images**: colour (H, W, 3) uint8 RGB; depth (H, W) float32 metres along the camera z axis
  (not along the ray), 0 where unknown; semantic (H, W) int32 instance ids, 0 = no instance.
* **Boxes**: axis-aligned in the world frame, ``(min xyz, max xyz)``.

Ground truth (``scene.json``) and its schema are described in :class:`GroundTruth`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics with optional OpenCV radial-tangential distortion.

    fx, fy, cx, cy are in pixels; (cx, cy) is measured with pixel centres at integer coordinates.
    ``distortion`` is (k1, k2, p1, p2).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def has_distortion(self) -> bool:
        return any(abs(d) > 0 for d in self.distortion)


@dataclass(frozen=True)
class Frame:
    """One view of the scene.

    c2w : (4, 4) float64 OpenCV camera-to-world in the world frame, or None when the folder has
        no poses yet (images-only layout).
    capture_point : index of the place the view was taken from (views from one point share a
        position), or -1 when unknown. Used to hold out whole capture points for evaluation.
    """

    index: int
    name: str
    image_path: Path
    intrinsics: Intrinsics
    c2w: np.ndarray | None = None
    depth_path: Path | None = None
    semantic_path: Path | None = None
    capture_point: int = -1


@dataclass(frozen=True)
class ObjectRecord:
    """One ground-truth object (or structural element such as a wall) from ``scene.json``.

    box_min, box_max : (3,) world-frame corners of the axis-aligned box, metres.
    mesh_faces : (start, stop) face range of this object in the ground-truth mesh, or None.
    support : id of the object it stands on (a cup on a table), or None (floor).
    inside : id of the object it is inside (a book in a shelf), or None.
    seen : how much of the capture shows it, in frames: its pixels in every semantic frame
        summed, over one frame's pixel count (0.01 = a hundredth of a frame); None where not
        recorded. See ``reason.sceneview.GroundTruthView``: what the capture hardly saw is not
        asked about.
    """

    id: int
    label: str
    room: int
    box_min: tuple[float, float, float]
    box_max: tuple[float, float, float]
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)
    mesh_faces: tuple[int, int] | None = None
    support: int | None = None
    inside: int | None = None
    seen: float | None = None

    @property
    def center(self) -> np.ndarray:
        return (np.asarray(self.box_min) + np.asarray(self.box_max)) / 2.0

    @property
    def size(self) -> np.ndarray:
        return np.asarray(self.box_max) - np.asarray(self.box_min)


@dataclass(frozen=True)
class RoomRecord:
    """One ground-truth room: ``floor_polygon`` is (n, 2) xy in metres, counter-clockwise."""

    id: int
    type: str
    floor_polygon: tuple[tuple[float, float], ...]
    floor_z: float = 0.0
    ceiling_z: float = 2.7


@dataclass(frozen=True)
class GroundTruth:
    """The scene graph stored in ``scene.json``.

    ``scene.json`` schema (version 1)::

        {"format": "clr3d-scene", "version": 1, "scene_id": str, "level": str, "seed": int,
         "up_axis": "z", "metric_scale": 1.0, "mesh": "gt/mesh.ply" | null,
         "rooms": [{"id", "type", "floor_polygon": [[x, y], ...], "floor_z", "ceiling_z"}],
         "objects": [{"id", "label", "room", "box_min", "box_max", "color", "mesh_faces",
                      "support", "inside", "seen" (optional)}],
         "structures": [same fields as objects; labels wall, floor, ceiling, door, window]}

    Instance ids are unique across ``objects`` and ``structures`` and are the values in the
    semantic images. ``objects`` are the things questions are asked about.
    """

    scene_id: str
    level: str
    rooms: tuple[RoomRecord, ...]
    objects: tuple[ObjectRecord, ...]
    structures: tuple[ObjectRecord, ...] = ()
    mesh_path: Path | None = None
    seed: int | None = None

    def labels(self) -> dict[int, str]:
        """Instance id -> label for objects and structures."""
        return {o.id: o.label for o in (*self.objects, *self.structures)}


@dataclass(frozen=True)
class SceneData:
    """A validated scene folder, converted to the conventions above.

    layout : "transforms", "colmap", "vqa" or "images".
    pose_source : where the poses came from, in words ("transforms.json", "COLMAP sparse/0", ...,
        or "none" for images only).
    metric : whether world units are metres.
    labels : instance id -> label from ``semantic.json`` (or the ground truth), if known.
    notes : things the loader assumed or skipped that a user should know (guessed intrinsics,
        a y-up world rotated to z-up), in words.
    """

    root: Path
    layout: str
    frames: tuple[Frame, ...]
    pose_source: str
    metric: bool
    ground_truth: GroundTruth | None = None
    labels: dict[int, str] = field(default_factory=dict)
    questions_path: Path | None = None
    notes: tuple[str, ...] = ()

    @property
    def has_poses(self) -> bool:
        return all(f.c2w is not None for f in self.frames)

    @property
    def has_depth(self) -> bool:
        return bool(self.frames) and all(f.depth_path is not None for f in self.frames)

    @property
    def has_semantic(self) -> bool:
        return bool(self.frames) and all(f.semantic_path is not None for f in self.frames)

    @property
    def output_dir(self) -> Path:
        """Where CLR3D writes results for this scene (``SCENE/.clr3d``)."""
        return self.root / ".clr3d"

    def camera_positions(self) -> np.ndarray:
        """(n, 3) float64 camera centres in the world frame (posed frames only)."""
        return np.array([f.c2w[:3, 3] for f in self.frames if f.c2w is not None]).reshape(-1, 3)
