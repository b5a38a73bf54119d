"""Typed containers of the segmentation stage: labelled voxels in, instances and rooms out.

Conventions: world frame of :mod:`clr3d_core.scene.structures` (metres, z up). The input is a
set of voxel nodes (for example the occupied nodes of a field's grid,
:mod:`clr3d_core.field.grid`): node ``k`` sits at ``points[k]``, and all nodes lie on one lattice
of spacing ``voxel_size``. Integer voxel indices are ``round((points - points.min(0)) /
voxel_size)``, xyz order. A node's *label* is an index into ``label_names`` (``-1``: unlabelled).
Boxes are axis-aligned ``(min xyz, max xyz)`` of the node positions, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class VoxelLabels:
    """Labelled voxel nodes: the input of instance and room segmentation.

    points : (M, 3) float64 node positions, world frame, metres (on one lattice).
    voxel_size : lattice spacing, metres.
    labels : (M,) int64 label index per node into ``label_names``; -1 = no label.
    label_names : the concept names, e.g. ("chair", "table", "wall", "floor").
    density : (M,) float32 volume density (post-activation) per node, or None (all kept).
    features : (M, D) float32 per-node features, or None.
    confidence : (M,) float32 per node, the probability in [0, 1] its label source gave its
        label (a learnt classifier's softmax), or None when labels are certain (masks, a mesh);
        see :mod:`clr3d_core.segment.confidence`.
    colours : (M, 3) float32 RGB in [0, 1] per node (the field's colour at the node), or None
        (not known: the mesh source); what :mod:`clr3d_core.segment.seams` cuts rows at.
    """

    points: np.ndarray
    voxel_size: float
    labels: np.ndarray
    label_names: tuple[str, ...]
    density: np.ndarray | None = None
    features: np.ndarray | None = None
    confidence: np.ndarray | None = None
    colours: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"voxel points must be (M, 3), got {pts.shape}")
        m = len(pts)
        if not np.isfinite(pts).all():
            raise InputError("voxel points contain NaN or inf")
        if not (np.isfinite(self.voxel_size) and self.voxel_size > 0):
            raise InputError(f"voxel_size must be positive, got {self.voxel_size}")
        lab = np.asarray(self.labels)
        if lab.shape != (m,) or not np.issubdtype(lab.dtype, np.integer):
            raise InputError(f"labels must be ({m},) integers, got {lab.shape} {lab.dtype}")
        if m and (lab.min() < -1 or lab.max() >= len(self.label_names)):
            raise InputError(f"labels must lie in [-1, {len(self.label_names) - 1}] "
                             f"({len(self.label_names)} label names)")
        if self.density is not None and np.shape(self.density) != (m,):
            raise InputError(f"density must be ({m},), got {np.shape(self.density)}")
        if self.features is not None and (np.ndim(self.features) != 2
                                          or len(self.features) != m):
            raise InputError(f"features must be ({m}, D), got {np.shape(self.features)}")
        if self.confidence is not None:
            conf = np.asarray(self.confidence)
            if conf.shape != (m,):
                raise InputError(f"confidence must be ({m},), got {conf.shape}")
            if m and not (np.isfinite(conf).all() and conf.min() >= 0 and conf.max() <= 1):
                raise InputError("confidence must lie in [0, 1]")
        if self.colours is not None:
            rgb = np.asarray(self.colours)
            if rgb.shape != (m, 3):
                raise InputError(f"colours must be ({m}, 3), got {rgb.shape}")
            if m and not (np.isfinite(rgb).all() and rgb.min() >= 0 and rgb.max() <= 1):
                raise InputError("colours must lie in [0, 1]")

    @staticmethod
    def from_scores(points: np.ndarray, voxel_size: float, scores: np.ndarray,
                    label_names: tuple[str, ...], min_score: float = 0.0,
                    density: np.ndarray | None = None,
                    features: np.ndarray | None = None) -> "VoxelLabels":
        """Labels by argmax of per-node concept scores (M, C); nodes whose best score is not
        above ``min_score`` get -1."""
        scores = np.asarray(scores)
        if scores.ndim != 2 or scores.shape[1] != len(label_names):
            raise InputError(f"scores must be (M, {len(label_names)}), got {scores.shape}")
        best = scores.argmax(1).astype(np.int64)
        best[scores.max(1) <= min_score] = -1
        return VoxelLabels(np.asarray(points, np.float64), float(voxel_size), best,
                           tuple(label_names), density, features)

    @property
    def n(self) -> int:
        return len(self.points)

    def ijk(self) -> np.ndarray:
        """(M, 3) int64 lattice indices relative to the lowest corner of the point set."""
        if self.n == 0:
            return np.zeros((0, 3), np.int64)
        lo = self.points.min(0)
        return np.rint((self.points - lo) / self.voxel_size).astype(np.int64)

    def label_index(self, name: str) -> int:
        """Index of ``name`` in ``label_names``, or -1 when absent."""
        return self.label_names.index(name) if name in self.label_names else -1


@dataclass(frozen=True)
class Instance:
    """One object instance found in the voxels.

    nodes : (n,) int64 indices into the input :class:`VoxelLabels` points.
    box_min, box_max : (3,) world-frame corners of the node positions, metres.
    room : id of the :class:`Room` it stands in, or -1 (no room known).
    """

    id: int
    label: str
    nodes: np.ndarray
    box_min: tuple[float, float, float]
    box_max: tuple[float, float, float]
    room: int = -1

    @property
    def n_voxels(self) -> int:
        return int(len(self.nodes))

    @property
    def center(self) -> np.ndarray:
        return (np.asarray(self.box_min) + np.asarray(self.box_max)) / 2.0

    def to_dict(self) -> dict:
        return {"id": self.id, "label": self.label, "voxels": self.n_voxels,
                "box_min": [round(float(v), 4) for v in self.box_min],
                "box_max": [round(float(v), 4) for v in self.box_max], "room": self.room}


@dataclass(frozen=True)
class FloorPlan:
    """The 2D room partition on a raster of the xy plane.

    origin : (2,) world xy of the centre of cell (0, 0), metres.
    cell_size : cell side, metres. Cell ``(i, j)`` (i along x, j along y) has centre
        ``origin + (i, j) * cell_size``.
    rooms : (nx, ny) int32 room id per cell, -1 outside every room.
    walls : (nx, ny) bool, cells holding a wall (barrier) voxel.
    """

    origin: tuple[float, float]
    cell_size: float
    rooms: np.ndarray
    walls: np.ndarray

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(n, 2) int64 cell indices of world points xy (n, 2), clipped to the raster."""
        ij = np.rint((np.asarray(xy, np.float64)[:, :2] - np.asarray(self.origin))
                     / self.cell_size).astype(np.int64)
        return np.clip(ij, 0, np.asarray(self.rooms.shape) - 1)

    def room_at(self, xy: np.ndarray) -> np.ndarray:
        """(n,) int32 room id of world points xy (n, 2) (-1 outside)."""
        ij = self.cell_of(xy)
        return self.rooms[ij[:, 0], ij[:, 1]]


@dataclass(frozen=True)
class Room:
    """One room of the floor plan.

    polygon : (n, 2) float64 world xy outline, counter-clockwise, metres.
    area : floor area of its cells, square metres.
    instance_ids : ids of the instances assigned to it.
    """

    id: int
    polygon: np.ndarray
    area: float
    instance_ids: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return {"id": self.id, "area_m2": round(self.area, 3),
                "polygon": [[round(float(x), 3), round(float(y), 3)] for x, y in self.polygon],
                "instance_ids": list(self.instance_ids)}


@dataclass(frozen=True)
class Segmentation:
    """Instances and rooms of one scene, with the method that produced the instances."""

    method: str
    instances: tuple[Instance, ...]
    rooms: tuple[Room, ...]
    plan: FloorPlan | None = None
    dropped: int = 0

    def count(self, label: str) -> int:
        return sum(1 for i in self.instances if i.label == label)

    def to_dict(self) -> dict:
        return {"method": self.method, "instances": [i.to_dict() for i in self.instances],
                "rooms": [r.to_dict() for r in self.rooms], "dropped_clusters": self.dropped}
