"""Splitting a labelled mesh into parts: the majority rule, names, --by, the background."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from clr3d_core.errors import InputError, SceneError
from clr3d_core.export import (ExportConfig, face_groups, safe_name, split_mesh, submesh,
                               unique_names)
from clr3d_core.prepare.structures import LabelledMesh

from export_scene import box_scene, make_mesh


def majority(labels) -> int:
    """Reference rule, written independently: the id >= 2 of 3 vertices share, if not negative."""
    label, count = Counter(int(v) for v in labels).most_common(1)[0]
    return label if count >= 2 and label >= 0 else -1


def test_face_groups_majority_rule():
    vertex = np.array([1, 1, 2, 3, -1, 5, 5])
    faces = np.array([[0, 1, 2], [2, 5, 6], [5, 2, 6], [0, 2, 3], [4, 4, 5], [4, 5, 6],
                      [2, 0, 1]])
    assert face_groups(vertex, faces).tolist() == [1, 5, 5, -1, -1, 5, 1]


@pytest.mark.parametrize("by", ["instance", "concept", "room"])
def test_every_face_goes_to_its_majority_part(by, tmp_path):
    prepared = box_scene(tmp_path)
    mesh = prepared.mesh
    split = split_mesh(mesh, by, prepared.instances, prepared.rooms)
    # every source face is in exactly one part, with its vertices' positions and colours
    seen = Counter()
    for part in split.parts:
        assert part.faces.min() >= 0 and part.faces.max() < part.n_vertices
        used = np.unique(part.faces)
        assert used.tolist() == list(range(part.n_vertices)), "unused vertices must be dropped"
        np.testing.assert_array_equal(part.vertices, mesh.vertices[part.source])
        np.testing.assert_array_equal(part.colors, mesh.colors[part.source])
        for face in part.source[part.faces]:
            key = tuple(sorted(face.tolist()))
            seen[key] += 1
            expected = majority(getattr(mesh, by)[face])
            assert expected == part.id, (by, part.name, face)
    source = Counter(tuple(sorted(f.tolist())) for f in mesh.faces)
    assert seen == source


def test_instance_parts_names_counts_and_empty(tmp_path):
    prepared = box_scene(tmp_path)
    split = split_mesh(prepared.mesh, "instance", prepared.instances, prepared.rooms)
    parts = {p.name: p for p in split.parts}
    assert list(parts) == ["chair_0", "chair_1", "table_2", "sofa_3", "background"]
    # chair 0: its box only; the unused vertex and the no-majority triangle are not in it
    assert (parts["chair_0"].n_vertices, parts["chair_0"].n_faces) == (8, 12)
    # table 2: its box and the triangle whose vertices are in instances 4, 2, 2
    assert (parts["table_2"].n_vertices, parts["table_2"].n_faces) == (11, 13)
    # floor + wall + the triangle in instances 0, 1, 2
    assert (parts["background"].n_vertices, parts["background"].n_faces) == (19, 25)
    assert parts["background"].background and parts["background"].id == -1
    assert split.empty == ((4, "lamp"),)
    assert parts["chair_1"].room == 0 and parts["sofa_3"].room == 1
    assert parts["table_2"].box_min == (2.2, 1.0, 0.0)
    assert parts["table_2"].box_max == (3.5, 2.0, 0.75)
    assert parts["chair_0"].color == tuple(
        int(v) for v in np.rint(prepared.mesh.colors[16:24].mean(axis=0)))


def test_by_changes_the_grouping(tmp_path):
    prepared = box_scene(tmp_path)
    names = {by: [p.name for p in split_mesh(prepared.mesh, by, prepared.instances,
                                            prepared.rooms).parts]
             for by in ("instance", "concept", "room")}
    assert names["concept"] == ["concept_floor", "concept_wall", "concept_chair",
                                "concept_table", "concept_sofa"]
    assert names["room"] == ["kitchen_0", "room_1", "background"]
    concept = {p.name: p for p in split_mesh(prepared.mesh, "concept").parts}
    # the two touching chairs are one concept part, with the triangle chairs outvote the table in
    assert (concept["concept_chair"].n_vertices, concept["concept_chair"].n_faces) == (19, 25)
    assert concept["concept_chair"].rooms == (0, 1)
    assert concept["concept_chair"].room == 0


def test_background_is_optional(tmp_path):
    prepared = box_scene(tmp_path)
    kept = split_mesh(prepared.mesh, "instance", prepared.instances, background=True)
    dropped = split_mesh(prepared.mesh, "instance", prepared.instances, background=False)
    assert "background" in [p.name for p in kept.parts]
    assert "background" not in [p.name for p in dropped.parts]
    assert sum(p.n_faces for p in kept.parts) == prepared.mesh.n_faces
    assert sum(p.n_faces for p in dropped.parts) == prepared.mesh.n_faces - 25


def test_unknown_ids_get_generic_labels():
    mesh = make_mesh()
    split = split_mesh(mesh, "instance")  # no instance table given
    assert [p.name for p in split.parts][:4] == ["object_0", "object_1", "object_2", "object_3"]
    rooms = split_mesh(mesh, "room")
    assert [p.name for p in rooms.parts] == ["room_0", "room_1", "background"]


def test_names_are_safe_and_unique():
    assert safe_name("Coffee Table/../x") == "coffee_table_x"
    assert safe_name("  ") == "part"
    assert safe_name("CON") == "con_"
    assert safe_name("tv-stand 2") == "tv-stand_2"
    assert unique_names(["a", "b", "a", "a"]) == ["a", "b", "a_2", "a_3"]
    mesh = make_mesh()
    clash = LabelledMesh(mesh.vertices, mesh.faces, mesh.colors, mesh.concept, mesh.instance,
                         mesh.room, ("floor", "wall", "tv stand", "tv_stand", "sofa"))
    names = [p.name for p in split_mesh(clash, "concept").parts]
    assert names[2:4] == ["concept_tv_stand", "concept_tv_stand_2"]


def test_submesh_reindexes():
    mesh = make_mesh()
    source, faces = submesh(mesh, np.array([24, 25]))
    np.testing.assert_array_equal(source[faces], mesh.faces[[24, 25]])
    assert source.tolist() == sorted(set(mesh.faces[[24, 25]].ravel().tolist()))


def test_bad_inputs_are_refused():
    mesh = make_mesh()
    with pytest.raises(InputError, match="grouping"):
        split_mesh(mesh, "colour")
    with pytest.raises(InputError, match="format"):
        ExportConfig(format="stl")
    with pytest.raises(InputError, match="grouping .object."):
        ExportConfig(by="object")
    with pytest.raises(InputError, match="colouring"):
        ExportConfig(colours="rainbow")
    few = LabelledMesh(mesh.vertices, mesh.faces, mesh.colors, mesh.concept, mesh.instance,
                       mesh.room, ("floor", "wall"))
    with pytest.raises(SceneError, match="concept index 4 has no name"):
        split_mesh(few, "concept")
    with pytest.raises(InputError, match="LabelledMesh"):
        split_mesh("mesh.ply", "instance")
