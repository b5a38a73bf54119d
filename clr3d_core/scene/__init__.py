"""Scene folders: detect the layout, validate it, convert it to one typed :class:`SceneData`.

``load_scene(path)`` is the entry point; :mod:`.images` reads a frame's colour, depth and
instance images; :mod:`.transforms` and :mod:`.ground_truth` also write the files the procedural
generator produces. Conventions are written in :mod:`.structures`.
"""

from .folder import detect_layout, load_scene
from .structures import Frame, GroundTruth, Intrinsics, ObjectRecord, RoomRecord, SceneData

__all__ = ["Frame", "GroundTruth", "Intrinsics", "ObjectRecord", "RoomRecord", "SceneData",
           "detect_layout", "load_scene"]
