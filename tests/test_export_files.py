"""Writing exports: every format reloaded with trimesh against the manifest, no overwrite
without force, nothing half-written on failure or cancel."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from clr3d_core.errors import Cancelled, InputError, OutputExistsError
from clr3d_core.export import ExportConfig, export_mesh, export_prepared, writers
from clr3d_core.jobs import CancelToken

from export_scene import box_scene, make_mesh


def load_parts(out, manifest) -> dict[str, trimesh.Trimesh]:
    """Part name -> the mesh reloaded from the export folder, as the manifest says."""
    if manifest["format"] == "glb":
        scene = trimesh.load(out / "scene.glb", process=False)
        assert isinstance(scene, trimesh.Scene)
        meshes = {}
        for node in scene.graph.nodes_geometry:
            matrix, geometry = scene.graph[node]
            np.testing.assert_allclose(matrix, manifest["glb_root"]["matrix"])
            meshes[node] = scene.geometry[geometry]
        return meshes
    return {p["name"]: trimesh.load(out / p["file"], process=False) for p in manifest["parts"]}


@pytest.mark.parametrize("fmt", ["ply", "obj", "glb"])
@pytest.mark.parametrize("by", ["instance", "room"])
def test_every_format_reloads_as_the_manifest_says(fmt, by, tmp_path):
    prepared = box_scene(tmp_path / "scene")
    out = tmp_path / "export"
    result = export_prepared(prepared, out, ExportConfig(by=by, format=fmt))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest == json.loads(json.dumps(result.manifest))
    assert (manifest["by"], manifest["format"], manifest["scene"]) == (by, fmt,
                                                                       str(tmp_path / "scene"))
    expected_files = (["scene.glb"] if fmt == "glb" else
                      sorted(f"{p.name}.{fmt}" for p in result.split.parts))
    assert manifest["files"] == expected_files
    assert sorted(f.name for f in out.iterdir()) == sorted([*expected_files, "manifest.json"])
    meshes = load_parts(out, manifest)
    assert sorted(meshes) == sorted(p["name"] for p in manifest["parts"])
    parts = {p.name: p for p in result.split.parts}
    for entry in manifest["parts"]:
        mesh, part = meshes[entry["name"]], parts[entry["name"]]
        assert isinstance(mesh, trimesh.Trimesh)
        assert (len(mesh.vertices), len(mesh.faces)) == (entry["vertices"], entry["faces"])
        np.testing.assert_allclose(mesh.vertices, part.vertices, atol=1e-6)
        np.testing.assert_array_equal(mesh.faces, part.faces)
        colours = np.asarray(mesh.visual.vertex_colors)[:, :3]
        np.testing.assert_array_equal(colours, part.colors)
        assert np.rint(colours.mean(axis=0)).astype(int).tolist() == entry["colour"]
        np.testing.assert_allclose(mesh.bounds, [entry["box"]["min"], entry["box"]["max"]],
                                   atol=1e-6)
        assert entry["file"] == ("scene.glb" if fmt == "glb" else f"{entry['name']}.{fmt}")
        assert entry.get("node") == (entry["name"] if fmt == "glb" else None)


def test_obj_names_its_object_and_needs_no_material(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    export_prepared(prepared, tmp_path / "out", ExportConfig(format="obj"))
    text = (tmp_path / "out" / "chair_0.obj").read_text()
    assert "\no chair_0\n" in text
    assert "mtllib" not in text and "usemtl" not in text
    first = next(line for line in text.splitlines() if line.startswith("v "))
    assert len(first.split()) == 7  # v x y z r g b
    assert not list((tmp_path / "out").glob("*.mtl"))


def test_glb_root_turns_z_up_into_y_up(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    export_prepared(prepared, tmp_path / "out", ExportConfig(format="glb", by="concept"))
    scene = trimesh.load(tmp_path / "out" / "scene.glb", process=False)
    upright = scene.to_geometry()
    # the wall is 2.5 m high in z (world); the viewer's up is y
    assert upright.bounds[1, 1] == pytest.approx(2.5)
    assert upright.bounds[0, 1] == pytest.approx(-0.05)


def test_manifest_lists_instances_and_rooms(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    result = export_prepared(prepared, tmp_path / "out")
    entries = {p["name"]: p for p in result.manifest["parts"]}
    chair = entries["chair_1"]
    assert (chair["id"], chair["label"], chair["room"], chair["rooms"]) == (1, "chair", 0, [0])
    assert chair["box"] == {"min": [1.0, 0.5, 0.0], "max": [1.5, 1.0, 0.9]}
    assert result.manifest["empty"] == [{"id": 4, "label": "lamp"}]
    assert entries["background"]["background"] is True
    assert "two of its three vertices" in result.manifest["rule"]
    assert set(result.to_dict()) >= {"out", "parts", "format", "by", "manifest"}


def test_no_background_leaves_it_out(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    result = export_prepared(prepared, tmp_path / "out", ExportConfig(background=False))
    assert "background" not in [p["name"] for p in result.manifest["parts"]]
    assert not (tmp_path / "out" / "background.ply").exists()
    assert result.manifest["background"] is False


def test_existing_files_are_kept_without_force(tmp_path, folder_snapshot):
    prepared = box_scene(tmp_path / "scene")
    out = tmp_path / "out"
    export_prepared(prepared, out)
    before = folder_snapshot(out)
    with pytest.raises(OutputExistsError) as err:
        export_prepared(prepared, out)
    assert str(out / "background.ply") in str(err.value) and "--force" in str(err.value)
    assert folder_snapshot(out) == before
    # another grouping still collides on manifest.json, and says so
    with pytest.raises(OutputExistsError, match="manifest.json"):
        export_prepared(prepared, out, ExportConfig(by="concept"))
    assert folder_snapshot(out) == before


def test_force_replaces_the_previous_export_and_keeps_other_files(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    out = tmp_path / "out"
    export_prepared(prepared, out)
    (out / "notes.txt").write_text("mine")
    result = export_prepared(prepared, out, ExportConfig(by="concept"), force=True)
    names = sorted(f.name for f in out.iterdir())
    assert names == sorted(["notes.txt", "manifest.json",
                            *(f"{p['name']}.ply" for p in result.manifest["parts"])])
    assert not (out / "chair_0.ply").exists()  # the instance export's files are gone
    assert json.loads((out / "manifest.json").read_text())["by"] == "concept"


def test_into_a_folder_with_other_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "readme.md").write_text("keep")
    result = export_mesh(make_mesh(), out, ExportConfig(format="glb"))
    assert sorted(f.name for f in out.iterdir()) == ["manifest.json", "readme.md", "scene.glb"]
    assert (out / "readme.md").read_text() == "keep"
    assert result.files[-1] == out / "manifest.json"


def test_a_failed_export_leaves_nothing(tmp_path, monkeypatch, folder_snapshot):
    prepared = box_scene(tmp_path / "scene")
    calls = []

    def broken(part):
        calls.append(part.name)
        if len(calls) == 3:
            raise OSError("disk full")
        return writers.ply_bytes(part)

    monkeypatch.setitem(writers.PER_PART, "ply", broken)
    with pytest.raises(OSError, match="disk full"):
        export_prepared(prepared, tmp_path / "new")
    assert not (tmp_path / "new").exists()
    assert list(tmp_path.iterdir()) == []  # no temporary folder left either
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("x")
    before = folder_snapshot(busy)
    calls.clear()
    with pytest.raises(OSError, match="disk full"):
        export_prepared(prepared, busy)
    assert folder_snapshot(busy) == before


def test_cancel_and_progress(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    token = CancelToken()
    seen = []

    def progress(done, total, message=""):
        seen.append((done, total, message))
        if done == 2:
            token.cancel()

    with pytest.raises(Cancelled):
        export_prepared(prepared, tmp_path / "out", progress=progress, cancel=token)
    assert not (tmp_path / "out").exists()
    assert seen[:2] == [(1, 5, "chair_0"), (2, 5, "chair_1")]


def test_bad_destinations(tmp_path):
    prepared = box_scene(tmp_path / "scene")
    target = tmp_path / "file.txt"
    target.write_text("x")
    with pytest.raises(InputError, match="is a file"):
        export_prepared(prepared, target)
    with pytest.raises(InputError, match="PreparedScene"):
        export_prepared(prepared.mesh, tmp_path / "out")
    with pytest.raises(InputError, match="nothing to export"):
        export_mesh(_unlabelled(), tmp_path / "out", ExportConfig(background=False))
    assert not (tmp_path / "out").exists()


def _unlabelled():
    from clr3d_core.prepare.structures import LabelledMesh

    m = make_mesh()
    none = np.full(m.n_vertices, -1, np.int64)
    return LabelledMesh(m.vertices, m.faces, m.colors, none, none, none, m.concept_names)


@pytest.mark.parametrize("by", ["instance", "concept", "room"])
def test_label_colours_paint_each_part_in_its_legend_colour(by, tmp_path):
    from clr3d_core.render import palette

    prepared = box_scene(tmp_path / "scene")
    result = export_prepared(prepared, tmp_path / "out", ExportConfig(by=by, colours="label"))
    assert result.manifest["colours"] == "label"
    for entry in result.manifest["parts"]:
        mesh = trimesh.load(tmp_path / "out" / entry["file"], process=False)
        colours = np.unique(np.asarray(mesh.visual.vertex_colors)[:, :3], axis=0)
        assert colours.tolist() == [entry["colour"]] == [entry["legend_colour"]]
        expected = (palette.UNLABELLED_RGB if entry["background"] else
                    palette.concept_color(entry["id"], entry["label"]) if by == "concept" else
                    palette.label_color(entry["id"]))
        assert tuple(entry["legend_colour"]) == expected
    # field colours are the default and differ from the legend
    field = export_prepared(prepared, tmp_path / "field", ExportConfig(by=by))
    assert [p["colour"] for p in field.manifest["parts"]] != [
        p["colour"] for p in result.manifest["parts"]]
