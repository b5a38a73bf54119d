"""Containers shared by the procedural house generator.

Local object frame (every :class:`ObjectModel` is built in it): metres, z up, the origin at the
centre of the object's footprint on the floor (the object's lowest point is z = 0), x across its
width, y along its depth, and its **front facing -y** (a chair's seat opens towards -y, a tv's
screen faces -y, a bed's foot is at -y). Placement rotates an object about z and translates it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.structures import GroundTruth


@dataclass
class PartMesh:
    """A triangle mesh with per-vertex colour.

    vertices : (n, 3) float64 positions.
    faces : (m, 3) int64 vertex indices, counter-clockwise seen from outside.
    colors : (n, 3) float32 RGB in [0, 1].
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray

    @staticmethod
    def empty() -> "PartMesh":
        return PartMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3), np.float32))

    @staticmethod
    def concat(parts: "list[PartMesh]") -> "PartMesh":
        """One mesh holding all ``parts`` (face indices re-based)."""
        if not parts:
            return PartMesh.empty()
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        return PartMesh(
            np.concatenate([p.vertices for p in parts]),
            np.concatenate([p.faces + o for p, o in zip(parts, offsets)]).astype(np.int64),
            np.concatenate([p.colors for p in parts]).astype(np.float32),
        )

    def transformed(self, rotation_z: float, translation: np.ndarray) -> "PartMesh":
        """This mesh rotated by ``rotation_z`` radians about z, then translated by (3,)."""
        c, s = np.cos(rotation_z), np.sin(rotation_z)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return PartMesh(self.vertices @ R.T + np.asarray(translation), self.faces, self.colors)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,) min and (3,) max corner."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


@dataclass(frozen=True)
class Surface:
    """A horizontal rectangle in the local object frame on which small objects can be put.

    kind : "top" (a table top, open above), "shelf" (inside an open shelf: limited height above),
        or "bed" (a mattress, for pillows).
    height : free height above the surface (metres); inf for "top".
    """

    kind: str
    z: float
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    height: float = float("inf")


@dataclass
class ObjectModel:
    """One generated object instance in its local frame (see the module docstring).

    size : (3,) extents along local x, y, z (metres).
    color : (3,) float main colour in [0, 1] (what a person would call its colour).
    surfaces : where small objects may be placed on or inside it.
    """

    label: str
    mesh: PartMesh
    size: np.ndarray
    color: np.ndarray
    surfaces: tuple[Surface, ...] = ()


@dataclass
class House:
    """A generated scene in the world frame (metres, z up, floor at z = 0).

    mesh : every triangle of the scene (structures and objects).
    face_ids : (m,) int32 instance id of each face of ``mesh`` (0 = none); ids match
        ``ground_truth`` objects and structures, whose ``mesh_faces`` give each one's
        contiguous face range in ``mesh``.
    """

    mesh: PartMesh
    face_ids: np.ndarray
    ground_truth: GroundTruth

