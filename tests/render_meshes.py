"""Tiny labelled meshes for the render tests, built from boxes in code."""

from __future__ import annotations

import numpy as np

from clr3d_core.prepare.structures import LabelledMesh

# the 12 triangles of a box over its 8 corners (corner k has bits x=k&1, y=k&2, z=k&4),
# counter-clockwise seen from outside
_BOX_FACES = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                       [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])


def box(lo, hi):
    """(8, 3) vertices and (12, 3) faces of the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    k = np.arange(8)
    corners = np.stack([np.where(k & 1, hi[0], lo[0]), np.where(k & 2, hi[1], lo[1]),
                        np.where(k & 4, hi[2], lo[2])], 1)
    return corners, _BOX_FACES.copy()


def mesh_of(parts, names):
    """A LabelledMesh of [(lo, hi, rgb, concept name, instance id, room id)] boxes."""
    vs, fs, cs, con, ins, rms = [], [], [], [], [], []
    n = 0
    for lo, hi, rgb, concept, instance, room in parts:
        v, f = box(lo, hi)
        vs.append(v)
        fs.append(f + n)
        n += len(v)
        cs.append(np.tile(np.asarray(rgb, np.uint8), (len(v), 1)))
        con.append(np.full(len(v), names.index(concept) if concept else -1))
        ins.append(np.full(len(v), instance))
        rms.append(np.full(len(v), room))
    cat = np.concatenate
    return LabelledMesh(cat(vs), cat(fs).astype(np.int64), cat(cs), cat(con).astype(np.int64),
                        cat(ins).astype(np.int64), cat(rms).astype(np.int64), tuple(names))


NAMES = ("floor", "wall", "chair", "table", "sofa")


def room_mesh():
    """Two rooms (x in [0, 3] room 0, [3, 6] room 1): a floor, a back wall, two touching chairs
    (instances 0, 1), a table (2) in room 0 and a sofa (3) in room 1."""
    return mesh_of([
        ((0, 0, -0.05), (6, 3, 0), (150, 120, 90), "floor", -1, 0),
        ((0, 3, 0), (6, 3.1, 2.5), (200, 200, 190), "wall", -1, -1),
        ((0.8, 1.2, 0), (1.3, 1.7, 0.9), (200, 40, 40), "chair", 0, 0),
        ((1.3, 1.2, 0), (1.8, 1.7, 0.9), (40, 200, 40), "chair", 1, 0),
        ((1.0, 2.0, 0), (2.2, 2.8, 0.75), (120, 80, 30), "table", 2, 0),
        ((4.0, 1.8, 0), (5.6, 2.7, 0.8), (40, 40, 200), "sofa", 3, 1),
    ], NAMES)
