"""Writing a generated scene as a complete scene folder.

The folder it makes (the layout itself is defined by :mod:`clr3d_core.scene`, whose writers this
module calls)::

    transforms.json          poses (nerfstudio convention), intrinsics, frame paths, capture_point
    images/NNNNN.png         colour, (H, W, 3) uint8
    depth/NNNNN.png          16-bit depth in millimetres along the camera z axis (0 = nothing hit)
    semantic/NNNNN.png       16-bit instance ids (0 = none)
    semantic.json            instance id -> label
    scene.json               ground truth (rooms, objects, structures; ``mesh`` = gt/mesh.ply)
    gt/mesh.ply              the whole coloured house mesh, faces in ``House.mesh`` order, so that
                             every record's ``mesh_faces`` range indexes it
    questions.json           3DMV-VQA-style questions about the ground truth (when asked for)
    generator.json           the generator settings that made the folder (written by
                             :func:`clr3d_core.datagen.generate.generate_scene`)

:class:`SceneWriter` writes frames one at a time as they are rendered (a house scene does not fit
in memory as images) into a folder that should be the temporary folder of
:func:`clr3d_core.storage.atomic_folder`, so that an interrupted run leaves nothing half-written.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from .. import storage
from ..errors import OutputExistsError
from ..scene.structures import Frame, Intrinsics
from .raycast import RenderedView
from .structures import House, PartMesh

log = logging.getLogger(__name__)

MESH_PATH = Path("gt") / "mesh.ply"
"""Where the ground-truth mesh goes, relative to the scene folder."""


def mesh_ply_bytes(mesh: PartMesh) -> bytes:
    """A binary PLY of ``mesh`` with 8-bit vertex colours; vertex and face order are kept."""
    import trimesh

    colors = np.clip(np.rint(np.asarray(mesh.colors) * 255), 0, 255).astype(np.uint8)
    tm = trimesh.Trimesh(vertices=np.asarray(mesh.vertices, dtype=np.float64),
                         faces=np.asarray(mesh.faces, dtype=np.int64),
                         vertex_colors=np.concatenate([colors, np.full((len(colors), 1), 255,
                                                                       np.uint8)], axis=1),
                         process=False, validate=False)
    return tm.export(file_type="ply", encoding="binary")


class SceneWriter:
    """Writes frames, then the scene's files, into ``root``.

    Parameters
    ----------
    root : an empty (normally temporary) folder.
    intrinsics : the camera of every frame.
    """

    def __init__(self, root: str | Path, intrinsics: Intrinsics) -> None:
        self.root = Path(root)
        if self.root.exists() and any(self.root.iterdir()):
            raise OutputExistsError("the scene writer needs an empty folder", self.root)
        self.intrinsics = intrinsics
        self.frames: list[Frame] = []

    def add(self, view: RenderedView, c2w: np.ndarray, capture_point: int) -> Frame:
        """Write one frame's colour, depth and instance images; returns its :class:`Frame`.

        c2w : (4, 4) OpenCV camera-to-world in the world frame (z up, metres).
        """
        from ..scene.images import depth_to_png16, ids_to_png16

        k = self.intrinsics
        if view.color.shape != (k.height, k.width, 3):
            raise ValueError(f"frame is {view.color.shape}, the camera is {k.width}x{k.height}")
        i = len(self.frames)
        name = f"{i:05d}"
        image = self.root / "images" / f"{name}.png"
        depth = self.root / "depth" / f"{name}.png"
        semantic = self.root / "semantic" / f"{name}.png"
        storage.write_png(image, view.color)
        storage.write_png(depth, depth_to_png16(view.depth))
        storage.write_png(semantic, ids_to_png16(view.ids))
        frame = Frame(index=i, name=name, image_path=image, intrinsics=k,
                      c2w=np.asarray(c2w, dtype=np.float64).copy(), depth_path=depth,
                      semantic_path=semantic, capture_point=int(capture_point))
        self.frames.append(frame)
        return frame

    def finish(self, house: House, questions: list | None = None) -> None:
        """Write transforms.json, semantic.json, scene.json, gt/mesh.ply and, if ``questions``
        (a list of :class:`~clr3d_core.datagen.questions.Question`) is given, questions.json."""
        from ..scene.folder import QUESTIONS_JSON, SCENE_JSON, SEMANTIC_JSON, TRANSFORMS_JSON
        from ..scene.ground_truth import write_ground_truth, write_semantic_json
        from ..scene.transforms import write_transforms_json

        if not self.frames:
            raise ValueError("a scene folder needs at least one frame")
        write_transforms_json(self.root / TRANSFORMS_JSON, self.frames, self.root)
        gt = dataclasses.replace(house.ground_truth, mesh_path=self.root / MESH_PATH)
        write_semantic_json(self.root / SEMANTIC_JSON, gt.labels())
        write_ground_truth(self.root / SCENE_JSON, gt)
        storage.write_bytes(self.root / MESH_PATH, mesh_ply_bytes(house.mesh))
        if questions is not None:
            from .questions import write_questions

            write_questions(self.root / QUESTIONS_JSON, questions)
        log.debug("wrote %d frames to %s", len(self.frames), self.root)
