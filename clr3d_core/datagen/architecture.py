"""Meshes of the building itself: walls with openings, floors, ceilings, doors and windows.

Everything is in the world frame (metres, z up, floor at z = 0) and built from a
:class:`~clr3d_core.datagen.floorplan.FloorPlan`. One :class:`StructurePiece` is one ground-truth
instance: a wall per :class:`~clr3d_core.datagen.floorplan.WallSegment`, a floor and a ceiling per
room, a door (frame plus a leaf standing open at 90 degrees) per doorway, a window (frame, sill and
glass) per window opening. Labels are exactly "wall", "floor", "ceiling", "door", "window".

Wall slabs (see the floor-plan module): a room owns the inner half of each shared wall and the whole
thickness of its exterior walls; at a reflex corner a slab reaches half a thickness past the corner
so that no gap shows from inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import appearance
from .floorplan import FloorPlan, Opening, WallSegment, points_in_polygon
from .parts import box, quads_mesh
from .structures import PartMesh

_WALL_COLORS = ((0.92, 0.90, 0.84), (0.86, 0.89, 0.90), (0.90, 0.86, 0.80), (0.82, 0.86, 0.80),
                (0.94, 0.92, 0.90), (0.88, 0.82, 0.78))
_CEILING_COLOR = (0.96, 0.96, 0.95)
_TILED_ROOMS = ("kitchen", "bathroom")
_FLOOR_CELL_M = 0.25
_FRAME_M = 0.05             # width of door and window frame members
_LEAF_THICKNESS_M = 0.04
_GLASS = (0.62, 0.76, 0.86)


@dataclass
class StructurePiece:
    """One structural instance: ``mesh`` in the world frame, ``color`` (3,) its main colour."""

    label: str
    room: int
    mesh: PartMesh
    color: np.ndarray


def _segment_box(wall: WallSegment, t0: float, t1: float, s0: float, s1: float, z0: float,
                 z1: float, paint) -> PartMesh:
    """The box spanning [t0, t1] along ``wall``, [s0, s1] along its inward normal, [z0, z1]."""
    d, n = wall.direction, wall.inward
    corners = np.array([wall.start + t * d + s * n for t in (t0, t1) for s in (s0, s1)])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return box((lo[0], lo[1], z0), (hi[0], hi[1], z1), paint)


def wall_mesh(plan: FloorPlan, wall: WallSegment, color: np.ndarray) -> PartMesh:
    """The slab of one wall segment with its door and window openings cut out."""
    h = plan.wall_thickness / 2
    height = plan.wall_height
    s0 = -h if wall.neighbour < 0 else 0.0
    t_start = -h if wall.reflex_start else 0.0
    t_end = wall.length + (h if wall.reflex_end else 0.0)
    cuts = [t_start, t_end]
    openings = plan.openings_on(wall)
    for _, a, b in openings:
        cuts += [a, b]
    cuts = sorted(set(round(c, 9) for c in cuts))
    parts = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a < 1e-6:
            continue
        mid = (a + b) / 2
        hit = [op for op, o0, o1 in openings if o0 - 1e-9 <= mid <= o1 + 1e-9]
        if not hit:
            parts.append(_segment_box(wall, a, b, s0, h, 0.0, height, color))
            continue
        op = hit[0]
        if op.z0 > 1e-6:
            parts.append(_segment_box(wall, a, b, s0, h, 0.0, op.z0, color))
        if op.z1 < height - 1e-6:
            parts.append(_segment_box(wall, a, b, s0, h, op.z1, height, color))
    return PartMesh.concat(parts)


def _cell_quads(cells: tuple[tuple[int, int], ...], g: float, z: float, step: float, up: bool
                ) -> tuple[np.ndarray, np.ndarray]:
    """Quads tiling the grid ``cells`` at height ``z``, ``step`` metres on a side."""
    k = max(1, int(round(g / step)))
    s = g / k
    quads = []
    for i, j in cells:
        for a in range(k):
            for b in range(k):
                x0, y0 = i * g + a * s, j * g + b * s
                q = [(x0, y0, z), (x0 + s, y0, z), (x0 + s, y0 + s, z), (x0, y0 + s, z)]
                quads.append(q if up else q[::-1])
    normals = np.tile([0.0, 0.0, 1.0 if up else -1.0], (len(quads), 1))
    return np.array(quads, dtype=np.float64), normals


def floor_mesh(plan: FloorPlan, room: int, rng: np.random.Generator
               ) -> tuple[PartMesh, np.ndarray]:
    """The floor of ``room`` (z = 0, facing up): wood planks, or tiles in kitchens and bathrooms."""
    r = plan.rooms[room]
    if r.type in _TILED_ROOMS:
        base = appearance.pick(rng, appearance.CERAMIC + appearance.TERRACOTTA)
        paint = appearance.checker(base, appearance.shade(base, 0.85), _FLOOR_CELL_M)
    else:
        base = appearance.pick(rng, appearance.WOOD)
        planks = [base, appearance.shade(base, 0.9), appearance.shade(base, 1.08)]
        paint = appearance.stripes(planks, axis=int(rng.integers(0, 2)), width=_FLOOR_CELL_M)
    quads, normals = _cell_quads(r.cells, plan.grid_m, 0.0, _FLOOR_CELL_M, up=True)
    return quads_mesh(quads, normals, paint), base


def ceiling_mesh(plan: FloorPlan, room: int) -> PartMesh:
    """The ceiling of ``room`` at the wall height, facing down, one quad per grid cell."""
    quads, normals = _cell_quads(plan.rooms[room].cells, plan.grid_m, plan.wall_height,
                                 plan.grid_m, up=False)
    return quads_mesh(quads, normals, _CEILING_COLOR)


def _opening_frame(plan: FloorPlan, op: Opening, room: int) -> tuple[np.ndarray, np.ndarray]:
    """(2,) unit direction along the opening and (2,) unit normal pointing into ``room``."""
    d = (op.end - op.start) / op.width
    n = np.array([-d[1], d[0]])
    probe = op.center + 0.3 * n
    if not points_in_polygon(probe[None], plan.rooms[room].polygon)[0]:
        n = -n
    return d, n


def _local_box(origin: np.ndarray, d: np.ndarray, n: np.ndarray, t: tuple[float, float],
               s: tuple[float, float], z: tuple[float, float], paint) -> PartMesh:
    corners = np.array([origin + a * d + b * n for a in t for b in s])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return box((lo[0], lo[1], z[0]), (hi[0], hi[1], z[1]), paint)


def _leaf_extent(plan: FloorPlan, op: Opening) -> tuple[tuple[float, float], tuple[float, float]]:
    """The open leaf of doorway ``op`` as ranges along the opening and into the swing room."""
    h = plan.wall_thickness / 2 + 0.01
    return (0.0, _LEAF_THICKNESS_M), (h, h + op.width - 0.02)


def door_leaf_bounds(plan: FloorPlan, op: Opening) -> tuple[np.ndarray, np.ndarray]:
    """(2,) min and (2,) max world xy corner of the open leaf of doorway ``op`` (it stands at
    the hinge jamb at ``op.start``, perpendicular to the wall, in ``op.swing_room``)."""
    d, n = _opening_frame(plan, op, op.swing_room)
    t, s = _leaf_extent(plan, op)
    corners = np.array([op.start + a * d + b * n for a in t for b in s])
    return corners.min(axis=0), corners.max(axis=0)


def door_mesh(plan: FloorPlan, op: Opening, color: np.ndarray) -> PartMesh:
    """A doorway's frame (two jambs and a head) and its leaf, opened 90 degrees into the swing
    room against the hinge jamb."""
    d, n = _opening_frame(plan, op, op.swing_room)
    h = plan.wall_thickness / 2 + 0.01
    w, top = op.width, op.z1
    f = _FRAME_M
    frame = appearance.shade(color, 0.85)
    parts = [
        _local_box(op.start, d, n, (-f, 0.0), (-h, h), (0.0, top + f), frame),
        _local_box(op.start, d, n, (w, w + f), (-h, h), (0.0, top + f), frame),
        _local_box(op.start, d, n, (-f, w + f), (-h, h), (top, top + f), frame),
        _local_box(op.start, d, n, *_leaf_extent(plan, op), (0.01, top - 0.01), color),
    ]
    return PartMesh.concat(parts)


def window_mesh(plan: FloorPlan, op: Opening, color: np.ndarray) -> PartMesh:
    """A window: a glass pane in the wall's middle plane, a frame around it and an inner sill."""
    room = op.rooms[0]
    d, n = _opening_frame(plan, op, room)
    h = plan.wall_thickness / 2
    w, z0, z1 = op.width, op.z0, op.z1
    f = _FRAME_M
    parts = [
        _local_box(op.start, d, n, (0.0, w), (-0.01, 0.01), (z0, z1), _GLASS),
        _local_box(op.start, d, n, (0.0, f), (-0.03, 0.03), (z0, z1), color),
        _local_box(op.start, d, n, (w - f, w), (-0.03, 0.03), (z0, z1), color),
        _local_box(op.start, d, n, (0.0, w), (-0.03, 0.03), (z1 - f, z1), color),
        _local_box(op.start, d, n, (w / 2 - f / 2, w / 2 + f / 2), (-0.03, 0.03), (z0, z1), color),
        _local_box(op.start, d, n, (-f, w + f), (-h, h + 0.05), (z0 - 0.03, z0), color),
    ]
    return PartMesh.concat(parts)


def build_structures(plan: FloorPlan, rng: np.random.Generator) -> list[StructurePiece]:
    """Every structural instance of ``plan``: per room its floor, ceiling and walls, then doors,
    then windows (a fixed order, so ids are stable for a seed)."""
    pieces: list[StructurePiece] = []
    wall_colors = [appearance.jitter(rng, _WALL_COLORS[int(rng.integers(len(_WALL_COLORS)))], 0.02)
                   for _ in plan.rooms]
    for r in plan.rooms:
        floor, floor_color = floor_mesh(plan, r.index, rng)
        pieces.append(StructurePiece("floor", r.index, floor, np.asarray(floor_color, float)))
        pieces.append(StructurePiece("ceiling", r.index, ceiling_mesh(plan, r.index),
                                     np.asarray(_CEILING_COLOR, float)))
        for wall in plan.walls:
            if wall.room == r.index:
                color = wall_colors[r.index]
                pieces.append(StructurePiece("wall", r.index, wall_mesh(plan, wall, color), color))
    for op in plan.doors:
        color = appearance.pick(rng, appearance.WOOD)
        pieces.append(StructurePiece("door", op.swing_room, door_mesh(plan, op, color), color))
    for op in plan.windows:
        color = appearance.pick(rng, ((0.95, 0.95, 0.95),) + appearance.WOOD[:2])
        pieces.append(StructurePiece("window", op.rooms[0], window_mesh(plan, op, color), color))
    return pieces
