"""Splitting a labelled mesh into parts: one per instance, concept or room.

The rule (the same for the three groupings): every vertex of the
:class:`~clr3d_core.prepare.structures.LabelledMesh` carries a group id (its instance id,
concept index or room id; negative: none). A face belongs to the group that **at least two of
its three vertices** carry; a face whose three vertices all differ, or whose majority id is
negative, belongs to no group and goes to the *background* part (walls, floor, unlabelled
surface, faces that straddle two objects). Every part is a mesh of its own: the vertices its
faces use, in their original order, with their colours, and the faces re-indexed; a vertex on
the border between two parts is copied into both. Vertices that no face of a part uses are
dropped. A group whose vertices never hold a majority of any face has no faces, exports nothing
and is listed in :attr:`MeshSplit.empty`.

Conventions: world frame of :mod:`clr3d_core.scene.structures` (metres, z up).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, SceneError
from ..prepare.structures import LabelledMesh
from ..reason.sceneview import Instance, Room
from ..render.palette import UNLABELLED_RGB, concept_color, label_color
from .config import COLOURS, GROUPINGS
from .names import safe_name, unique_names

BACKGROUND = "background"
"""Name and label of the part that holds the faces of no group."""


@dataclass(frozen=True)
class MeshPart:
    """One exported part.

    name : its file stem / glTF node name, unique within an export (``chair_3``).
    id : instance id, concept index or room id (-1 for the background).
    label : instance label, concept word or room type.
    room : the room it is in: the instance's room, the room itself, or (concepts, background,
        instances of unknown room) the room most of its vertices are in; -1 when none.
    rooms : every room id its vertices are in, ascending.
    vertices : (n, 3) float64 world frame, metres.
    faces : (m, 3) int64 indices into ``vertices``.
    colors : (n, 3) uint8 RGB per vertex.
    source : (n,) int64 index of each vertex in the source mesh.
    legend : its colour in the renderer's legend (:mod:`clr3d_core.render.palette`), RGB.
    background : whether it is the background part.
    """

    name: str
    id: int
    label: str
    room: int
    rooms: tuple[int, ...]
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    source: np.ndarray
    legend: tuple[int, int, int] = UNLABELLED_RGB
    background: bool = False

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def box_min(self) -> tuple[float, float, float]:
        """World-frame minimum corner of its vertices' axis-aligned box, metres."""
        return tuple(float(v) for v in self.vertices.min(axis=0))

    @property
    def box_max(self) -> tuple[float, float, float]:
        """World-frame maximum corner of its vertices' axis-aligned box, metres."""
        return tuple(float(v) for v in self.vertices.max(axis=0))

    @property
    def color(self) -> tuple[int, int, int]:
        """Its mean vertex colour, RGB 0..255."""
        return tuple(int(v) for v in np.rint(self.colors.astype(np.float64).mean(axis=0)))


@dataclass(frozen=True)
class MeshSplit:
    """The parts of a mesh under one grouping.

    by : "instance", "concept" or "room".
    parts : the groups in ascending id order, then the background part (if kept and not empty).
    empty : ``(id, label)`` of the groups that got no face under the majority rule.
    """

    by: str
    parts: tuple[MeshPart, ...]
    empty: tuple[tuple[int, str], ...] = ()


def face_groups(vertex_group: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The group of each face: the id at least two of its vertices share, else -1.

    vertex_group : (V,) int64 group id per vertex (negative: none).
    faces : (F, 3) int64 vertex indices.
    Returns (F,) int64; negative ids stay negative (-1).
    """
    a, b, c = np.asarray(vertex_group, np.int64)[np.asarray(faces, np.int64)].T
    out = np.where(b == c, b, -1)
    out = np.where((a == b) | (a == c), a, out)
    return np.where(out < 0, -1, out)


def submesh(mesh: LabelledMesh, face_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices used by ``mesh.faces[face_index]`` and those faces re-indexed.

    Returns ``(source, faces)``: (n,) int64 ascending indices of the used source vertices and
    (m, 3) int64 faces indexing into them.
    """
    faces = np.asarray(mesh.faces, np.int64)[face_index]
    source = np.unique(faces)
    remap = np.full(mesh.n_vertices, -1, np.int64)
    remap[source] = np.arange(len(source))
    return source, remap[faces]


def _majority_room(rooms: np.ndarray) -> int:
    rooms = rooms[rooms >= 0]
    if not len(rooms):
        return -1
    ids, counts = np.unique(rooms, return_counts=True)
    return int(ids[np.argmax(counts)])


def _colors(mesh: LabelledMesh) -> np.ndarray:
    colors = np.asarray(mesh.colors)
    if colors.dtype == np.uint8:
        return colors
    if not np.issubdtype(colors.dtype, np.integer) or (
            colors.size and (colors.min() < 0 or colors.max() > 255)):
        raise InputError(f"mesh colours must be uint8 RGB 0..255, got {colors.dtype} values")
    return colors.astype(np.uint8)


def _group_ids(mesh: LabelledMesh, by: str) -> np.ndarray:
    ids = np.asarray(getattr(mesh, by), np.int64)
    if by == "concept" and len(ids) and ids.max() >= len(mesh.concept_names):
        raise SceneError(f"the mesh's concept index {int(ids.max())} has no name (it has "
                         f"{len(mesh.concept_names)} concept names)")
    return ids


def split_mesh(mesh: LabelledMesh, by: str = "instance", instances: Sequence[Instance] = (),
               rooms: Sequence[Room] = (), background: bool = True,
               colours: str = "field") -> MeshSplit:
    """Split ``mesh`` into one part per instance, concept or room (see the module's rule).

    Parameters
    ----------
    mesh : the labelled surface mesh (world frame).
    by : "instance", "concept" or "room": which per-vertex id groups faces.
    instances : the scene's instances, for their labels and rooms (an id missing here is
        labelled "object").
    rooms : the scene's rooms, for their types (an id missing here is typed "room").
    background : also return the faces of no group as a part named "background".
    colours : "field" keeps the mesh's vertex colours; "label" paints every vertex of a part in
        its legend colour (the background grey).

    Instance parts are named ``<label>_<id>``, room parts ``<type>_<id>``, concept parts
    ``concept_<word>``, made safe by :func:`~clr3d_core.export.names.safe_name` and unique.
    """
    if not isinstance(mesh, LabelledMesh):
        raise InputError(f"expected a LabelledMesh, got {type(mesh).__name__}")
    if by not in GROUPINGS:
        raise InputError(f"unknown grouping {by!r}; choose one of {', '.join(GROUPINGS)}")
    if colours not in COLOURS:
        raise InputError(f"unknown colouring {colours!r}; choose one of {', '.join(COLOURS)}")
    vertex_group = _group_ids(mesh, by)
    group = face_groups(vertex_group, mesh.faces)
    colors = _colors(mesh)
    vertex_room = np.asarray(mesh.room, np.int64)
    by_instance = {int(i.id): i for i in instances}
    room_type = {int(r.id): r.type for r in rooms}

    listed = by_instance if by == "instance" else room_type if by == "room" else {}
    present = np.union1d(vertex_group, np.asarray(sorted(listed), np.int64))
    present = present[present >= 0]

    order = np.argsort(group, kind="stable")  # faces of one group are one run, in order
    sorted_group = group[order]
    entries: list[tuple[int, str, str, np.ndarray, int | None]] = []
    empty: list[tuple[int, str]] = []
    for gid in (int(g) for g in present):
        if by == "instance":
            inst = by_instance.get(gid)
            label = inst.label if inst is not None else "object"
            known = inst is not None and inst.room >= 0
            raw, room = f"{label}_{gid}", (int(inst.room) if known else None)
        elif by == "concept":
            label = mesh.concept_names[gid]
            raw, room = f"concept_{label}", None
        else:
            label = room_type.get(gid, "room")
            raw, room = f"{label}_{gid}", gid
        index = order[np.searchsorted(sorted_group, gid):
                      np.searchsorted(sorted_group, gid, side="right")]
        if not len(index):
            empty.append((gid, label))
            continue
        entries.append((gid, label, safe_name(raw), index, room))
    if background:
        index = order[:np.searchsorted(sorted_group, 0)]
        if len(index):
            entries.append((-1, BACKGROUND, BACKGROUND, index, None))

    names = unique_names(e[2] for e in entries)
    parts = []
    for (gid, label, _, index, room), name in zip(entries, names):
        source, faces = submesh(mesh, index)
        in_rooms = vertex_room[source]
        legend = (UNLABELLED_RGB if gid < 0 else
                  concept_color(gid, label) if by == "concept" else label_color(gid))
        rgb = (colors[source] if colours == "field" else
               np.tile(np.array(legend, np.uint8), (len(source), 1)))
        parts.append(MeshPart(
            name=name, id=gid, label=label,
            room=_majority_room(in_rooms) if room is None else room,
            rooms=tuple(int(r) for r in np.unique(in_rooms[in_rooms >= 0])),
            vertices=np.asarray(mesh.vertices, np.float64)[source], faces=faces,
            colors=rgb, source=source, legend=tuple(int(c) for c in legend),
            background=gid < 0))
    return MeshSplit(by=by, parts=tuple(parts), empty=tuple(empty))
