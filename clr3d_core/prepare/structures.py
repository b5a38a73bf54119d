"""What a *prepared* scene holds: its segmented voxels, instances, rooms and a labelled mesh.

Preparing a scene (:func:`clr3d_core.prepare.prepare_scene`) runs field -> pixel features ->
fused voxel labels -> instance and room segmentation once and keeps the result under
``SCENE/.clr3d/prepared/<features>/``; reasoning, rendering, export and the GUI read it from
there. Conventions: world frame of :mod:`clr3d_core.scene.structures` (metres, z up).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..reason.sceneview import Instance, Room


@dataclass(frozen=True)
class LabelledMesh:
    """The scene's surface mesh with, per vertex, what it belongs to.

    vertices : (V, 3) float64 world frame, metres.
    faces : (F, 3) int64 vertex indices, counter-clockwise seen from outside.
    colors : (V, 3) uint8 RGB from the field's colour grid.
    concept : (V,) int64 index into ``concept_names`` (-1: no concept).
    instance : (V,) int64 instance id (-1: not part of an instance, e.g. walls).
    room : (V,) int64 room id (-1: outside every room).
    concept_names : the concept words ``concept`` indexes.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    concept: np.ndarray
    instance: np.ndarray
    room: np.ndarray
    concept_names: tuple[str, ...]

    def __post_init__(self) -> None:
        v = np.shape(self.vertices)
        if len(v) != 2 or v[1] != 3:
            raise InputError(f"mesh vertices must be (V, 3), got {v}")
        if np.ndim(self.faces) != 2 or np.shape(self.faces)[1] != 3:
            raise InputError(f"mesh faces must be (F, 3), got {np.shape(self.faces)}")
        if np.shape(self.colors) != (v[0], 3):
            raise InputError(f"mesh colours must be ({v[0]}, 3), got {np.shape(self.colors)}")
        for name in ("concept", "instance", "room"):
            if np.shape(getattr(self, name)) != (v[0],):
                raise InputError(f"mesh {name} must be ({v[0]},), got "
                                 f"{np.shape(getattr(self, name))}")
        if len(self.faces) and (np.min(self.faces) < 0 or np.max(self.faces) >= v[0]):
            raise InputError("mesh faces index vertices that do not exist")

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)


@dataclass(frozen=True)
class PreparedScene:
    """A scene ready for questions, rendering and export.

    root : the scene folder.
    features : the pixel features it was prepared with ("lseg" or "semantic").
    method : the instance segmentation method ("default" or "dbscan").
    points : (M, 3) float64 world-frame centres of the labelled (occupied) voxels.
    voxel_size : their lattice spacing, metres.
    labels : (M,) int64 concept index per voxel into ``label_names`` (-1: none).
    label_names : the vocabulary the voxels were labelled with.
    node_instance : (M,) int64 instance id per voxel (-1: none).
    instances : the object instances (ids 0..n-1; ``points`` set to their voxel centres).
    rooms : the rooms (ids 0..r-1; ``type`` is inferred from the objects in them, or "room").
    mesh : the labelled surface mesh.
    notes : what was done or reused to get here, for people.
    instance_likeness : (n, K) float32, row ``i`` how much instance ``i`` looks like each of
        ``label_names`` (:mod:`clr3d_core.prepare.likeness`), or None (labels read from masks).
    """

    root: Path
    features: str
    method: str
    points: np.ndarray
    voxel_size: float
    labels: np.ndarray
    label_names: tuple[str, ...]
    node_instance: np.ndarray
    instances: tuple[Instance, ...]
    rooms: tuple[Room, ...]
    mesh: LabelledMesh
    notes: tuple[str, ...] = ()
    instance_likeness: np.ndarray | None = None

    def __post_init__(self) -> None:
        like = self.instance_likeness
        if like is not None and np.shape(like) != (len(self.instances), len(self.label_names)):
            raise InputError(f"instance likeness must be ({len(self.instances)}, "
                             f"{len(self.label_names)}), got {np.shape(like)}")

    def instance(self, instance_id: int) -> Instance:
        """The instance with ``instance_id``; :class:`InputError` when there is none."""
        for inst in self.instances:
            if inst.id == instance_id:
                return inst
        raise InputError(f"scene {self.root} has no instance {instance_id} "
                         f"({len(self.instances)} instances)")
