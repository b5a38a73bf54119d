"""A synthetic prepared scene built from boxes, with no fitting: fast input for the tests of
asking, rendering, export and the GUI.

Two rooms side by side on the floor x in [0, 6], y in [0, 3] (metres, z up), split by a wall at
x = 3. Room 0 (x < 3): two chairs touching each other and a table; room 1: a sofa and a tv.
``make_prepared(root)`` writes a loadable scene folder (transforms.json, 4 grey frames of
64x48 px on a ring looking at the middle) and the prepared cache for features "semantic", so
``load_prepared(root, "semantic")`` and ``prepare_scene(load_scene(root), "semantic")`` return it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from clr3d_core.prepare import LabelledMesh, PreparedScene, load_prepared, save_prepared
from clr3d_core.prepare.rooms import infer_room_type
from clr3d_core.reason.sceneview import Instance, Room

VS = 0.05
LABELS = ("chair", "table", "sofa", "tv", "wall", "floor")
# (label, room, box min, box max, colour); ids are the list order
OBJECTS = [
    ("chair", 0, (0.8, 0.8, 0.0), (1.3, 1.3, 0.9), (200, 40, 40)),
    ("chair", 0, (1.3, 0.8, 0.0), (1.8, 1.3, 0.9), (200, 90, 40)),
    ("table", 0, (0.8, 1.8, 0.0), (2.0, 2.6, 0.75), (120, 80, 40)),
    ("sofa", 1, (3.6, 0.3, 0.0), (5.4, 1.2, 0.8), (40, 60, 200)),
    ("tv", 1, (4.2, 2.7, 0.5), (5.0, 2.85, 1.1), (20, 20, 20)),
]
STRUCTURES = [
    ("floor", -1, (0.0, 0.0, -0.05), (6.0, 3.0, 0.0), (180, 170, 150)),
    ("wall", -1, (2.95, 0.0, 0.0), (3.05, 1.0, 2.5), (230, 230, 220)),
    ("wall", -1, (2.95, 2.0, 0.0), (3.05, 3.0, 2.5), (230, 230, 220)),
]
ROOM_POLYGONS = (((0.0, 0.0), (3.0, 0.0), (3.0, 3.0), (0.0, 3.0)),
                 ((3.0, 0.0), (6.0, 0.0), (6.0, 3.0), (3.0, 3.0)))


def _box(lo, hi):
    """(8, 3) vertices and (12, 3) outward faces of the box [lo, hi]."""
    import trimesh

    m = trimesh.creation.box(bounds=np.array([lo, hi], float))
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def _shell(lo, hi):
    axes = [np.arange(np.floor(a / VS), np.ceil(b / VS) + 1) * VS for a, b in zip(lo, hi)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return g


def _mesh_and_voxels():
    verts, faces, colors, concept, inst, room = [], [], [], [], [], []
    points, labels, node_inst = [], [], []
    offset = 0
    for k, (label, r, lo, hi, colour) in enumerate(OBJECTS + STRUCTURES):
        is_object = k < len(OBJECTS)
        v, f = _box(lo, hi)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
        n = len(v)
        colors.append(np.tile(np.array(colour, np.uint8), (n, 1)))
        concept.append(np.full(n, LABELS.index(label)))
        inst.append(np.full(n, k if is_object else -1))
        room.append(np.where(v[:, 0] < 3.0, 0, 1) if not is_object else np.full(n, r))
        p = _shell(lo, hi)
        points.append(p)
        labels.append(np.full(len(p), LABELS.index(label)))
        node_inst.append(np.full(len(p), k if is_object else -1))
    mesh = LabelledMesh(np.concatenate(verts), np.concatenate(faces),
                        np.concatenate(colors), np.concatenate(concept).astype(np.int64),
                        np.concatenate(inst).astype(np.int64),
                        np.concatenate(room).astype(np.int64), LABELS)
    return (mesh, np.concatenate(points), np.concatenate(labels).astype(np.int64),
            np.concatenate(node_inst).astype(np.int64))


def _write_scene_folder(root: Path) -> None:
    from clr3d_core import storage
    from clr3d_core.render.camera import look_at
    from clr3d_core.scene.structures import Frame, Intrinsics
    from clr3d_core.scene.transforms import write_transforms_json

    w, h = 64, 48
    k = Intrinsics(fx=40.0, fy=40.0, cx=(w - 1) / 2, cy=(h - 1) / 2, width=w, height=h)
    frames = []
    for i in range(4):
        a = 2 * np.pi * i / 4 + np.pi / 4
        path = root / "images" / f"{i:04d}.png"
        storage.write_png(path, np.full((h, w, 3), 128, np.uint8))
        eye = (3.0 + 4.5 * np.cos(a), 1.5 + 4.5 * np.sin(a), 3.0)
        frames.append(Frame(index=i, name=f"{i:04d}", image_path=path, intrinsics=k,
                            c2w=look_at(np.array(eye), np.array((3.0, 1.5, 0.5)))))
    write_transforms_json(root / "transforms.json", frames, root)


def make_prepared(root: Path) -> PreparedScene:
    """Write the synthetic scene folder and its prepared cache under ``root``; return it."""
    root = Path(root)
    _write_scene_folder(root)
    mesh, points, labels, node_inst = _mesh_and_voxels()
    instances = tuple(
        Instance(k, label, r, lo, hi, points[node_inst == k])
        for k, (label, r, lo, hi, _) in enumerate(OBJECTS))
    rooms = tuple(Room(r, infer_room_type(i.label for i in instances if i.room == r), poly)
                  for r, poly in enumerate(ROOM_POLYGONS))
    prepared = PreparedScene(root, "semantic", "default", points, VS, labels, LABELS, node_inst,
                             instances, rooms, mesh, ("synthetic test scene",))
    save_prepared(prepared)
    loaded = load_prepared(root, "semantic")
    assert loaded is not None, "the synthetic prepared scene did not load back"
    return loaded
