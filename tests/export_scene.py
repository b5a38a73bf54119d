"""A tiny prepared scene built from boxes (no fitting), for the export tests.

Concepts: floor 0, wall 1, chair 2, table 3, sofa 4. Instances: chair 0 and chair 1 (touching,
room 0 "kitchen"), table 2 and sofa 3 (room 1 "room"), lamp 4 (listed, but its only vertex is
outvoted, so it has no face). The floor spans both rooms (vertices at x < 2 are in room 0). Two
extra triangles test the majority rule: one whose vertices are in instances 0, 1, 2 (no
majority: background when grouping by instance, chair when grouping by concept) and one in
instances 4, 2, 2 (table). One vertex of chair 0 is used by no face.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from clr3d_core.prepare.structures import LabelledMesh, PreparedScene
from clr3d_core.reason.sceneview import Instance, Room

CONCEPTS = ("floor", "wall", "chair", "table", "sofa")

# (box min, box max, concept, instance, room (-1: by x), rgb)
BOXES = (
    ((0.0, 0.0, -0.05), (4.0, 3.0, 0.0), 0, -1, None, (120, 100, 80)),
    ((0.0, 2.9, 0.0), (4.0, 3.0, 2.5), 1, -1, -1, (230, 230, 220)),
    ((0.5, 0.5, 0.0), (1.0, 1.0, 0.9), 2, 0, 0, (200, 30, 30)),
    ((1.0, 0.5, 0.0), (1.5, 1.0, 0.9), 2, 1, 0, (30, 200, 30)),
    ((2.5, 1.0, 0.0), (3.5, 2.0, 0.75), 3, 2, 1, (30, 30, 200)),
    ((2.6, 2.2, 0.0), (3.8, 2.8, 0.8), 4, 3, 1, (200, 200, 30)),
)


def box_mesh(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """(8, 3) corners and (12, 3) outward counter-clockwise triangles of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    vertices = lo + corners * (hi - lo)
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    faces = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return vertices, np.array(faces, np.int64)


def make_mesh() -> LabelledMesh:
    verts, faces, colors, concept, instance, room = [], [], [], [], [], []
    n = 0
    for k, (lo, hi, c, inst, r, rgb) in enumerate(BOXES):
        v, f = box_mesh(lo, hi)
        verts.append(v)
        faces.append(f + n)
        shade = np.arange(8)[:, None] * 3 + k  # per-vertex variation of the box colour
        colors.append(np.clip(np.array(rgb)[None] + shade, 0, 255))
        concept.append(np.full(8, c))
        instance.append(np.full(8, inst))
        room.append(np.where(v[:, 0] < 2.0, 0, 1) if r is None else np.full(8, r))
        n += 8
    extra = np.array([[1.2, 1.2, 0.0], [1.3, 1.2, 0.0], [1.25, 1.3, 0.1],   # instances 0, 1, 2
                      [2.2, 1.2, 0.0], [2.3, 1.2, 0.0], [2.25, 1.3, 0.1],   # instances 4, 2, 2
                      [0.7, 0.7, 0.5]])                                     # unused, chair 0
    verts.append(extra)
    faces.append(np.array([[n, n + 1, n + 2], [n + 3, n + 4, n + 5]]))
    colors.append(np.array([[10, 20, 30], [40, 50, 60], [70, 80, 90], [15, 25, 35],
                            [45, 55, 65], [75, 85, 95], [1, 2, 3]]))
    concept.append(np.array([2, 2, 3, 3, 3, 3, 2]))
    instance.append(np.array([0, 1, 2, 4, 2, 2, 0]))
    room.append(np.array([0, 0, 1, 1, 1, 1, 0]))
    return LabelledMesh(vertices=np.concatenate(verts), faces=np.concatenate(faces),
                        colors=np.concatenate(colors).astype(np.uint8),
                        concept=np.concatenate(concept).astype(np.int64),
                        instance=np.concatenate(instance).astype(np.int64),
                        room=np.concatenate(room).astype(np.int64), concept_names=CONCEPTS)


def make_instances() -> tuple[Instance, ...]:
    out = [Instance(inst, CONCEPTS[c], r, lo, hi) for lo, hi, c, inst, r, _ in BOXES if inst >= 0]
    out.append(Instance(4, "lamp", 1, (2.2, 1.2, 0.0), (2.3, 1.3, 0.1)))
    return tuple(out)


def box_scene(root: Path) -> PreparedScene:
    """The box scene as a :class:`PreparedScene` of ``root`` (nothing is written)."""
    mesh = make_mesh()
    return PreparedScene(root=Path(root), features="semantic", method="default",
                         points=mesh.vertices.copy(), voxel_size=0.04, labels=mesh.concept,
                         label_names=CONCEPTS, node_instance=mesh.instance,
                         instances=make_instances(),
                         rooms=(Room(0, "kitchen"), Room(1, "room")), mesh=mesh)
