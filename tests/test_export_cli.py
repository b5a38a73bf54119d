"""``clr3d export``: on the synthetic prepared scene, JSON output, --by/--format, refusal
without --force, preparing a scene that has no cache, bad scene folders."""

from __future__ import annotations

import json

import pytest
import trimesh

from clr3d_core.cli import main as cli_main

from export_scene import box_scene
from prepared_fixture import OBJECTS, make_prepared


@pytest.fixture
def export(monkeypatch, capsys):
    """``export(*args) -> (exit code, stdout, stderr)`` of ``clr3d export ARGS`` in-process."""
    monkeypatch.setattr(cli_main, "COMMAND_MODULES", ("export",))

    def run(*args):
        capsys.readouterr()
        rc = cli_main.main(["export", *map(str, args)])
        out, err = capsys.readouterr()
        return rc, out, err

    return run


def test_export_is_registered():
    assert "export" in cli_main.COMMAND_MODULES


def test_export_json_and_refusal(export, tmp_path, folder_snapshot):
    root = tmp_path / "scene"
    make_prepared(root)
    out = tmp_path / "out"
    rc, stdout, err = export(root, "--out", out, "--features", "semantic", "--json")
    assert rc == 0, err
    r = json.loads(stdout)
    assert {"out", "parts", "format", "by", "manifest"} <= set(r)
    assert (r["by"], r["format"], r["out"]) == ("instance", "ply", str(out))
    names = [p["name"] for p in r["parts"]]
    assert names == [f"{label}_{k}" for k, (label, *_) in enumerate(OBJECTS)] + ["background"]
    for p in r["parts"]:
        mesh = trimesh.load(out / p["file"], process=False)
        assert (len(mesh.vertices), len(mesh.faces)) == (p["vertices"], p["faces"])
        if not p["background"]:  # an object is one box of one colour
            assert mesh.visual.vertex_colors[0, :3].tolist() == p["colour"]
            assert p["colour"] == list(OBJECTS[p["id"]][4])
    assert json.loads((out / "manifest.json").read_text())["parts"] == r["parts"]

    before = folder_snapshot(out)
    rc, stdout, err = export(root, "--out", out, "--features", "semantic")
    assert rc == 2
    assert "already exists" in err and str(out / "background.ply") in err and "--force" in err
    assert folder_snapshot(out) == before

    rc, stdout, err = export(root, "--out", out, "--features", "semantic", "--by", "room",
                             "--format", "glb", "--no-background", "--force")
    assert rc == 0, err
    assert "exported 2 parts by room as glb" in stdout
    assert sorted(f.name for f in out.iterdir()) == ["manifest.json", "scene.glb"]
    scene = trimesh.load(out / "scene.glb", process=False)
    rooms = json.loads((out / "manifest.json").read_text())["parts"]
    assert sorted(scene.graph.nodes_geometry) == sorted(p["name"] for p in rooms)
    assert [p["id"] for p in rooms] == [0, 1]


def test_export_default_folder_and_concepts(export, tmp_path):
    root = tmp_path / "scene"
    make_prepared(root)
    rc, stdout, err = export(root, "--features", "semantic", "--by", "concept", "--format",
                             "obj", "--colours", "label", "--json")
    assert rc == 0, err
    r = json.loads(stdout)
    assert r["out"] == str(root / ".clr3d" / "export" / "semantic-concept-obj")
    names = {p["name"] for p in r["parts"]}
    assert {"concept_chair", "concept_table", "concept_sofa", "concept_tv", "concept_wall",
            "concept_floor"} == names
    chairs = next(p for p in r["parts"] if p["name"] == "concept_chair")
    assert (chairs["vertices"], chairs["faces"]) == (16, 24)  # the two chairs in one part
    assert chairs["colour"] == chairs["legend_colour"]


def test_export_prepares_a_scene_without_cache(export, tmp_path, tiny_scene, monkeypatch):
    import clr3d_core.prepare as prepare

    root = tiny_scene(n=2)
    calls = []

    def fake_prepare(scene, features="lseg", **kwargs):
        calls.append((scene.root, features, kwargs.get("preset")))
        return box_scene(scene.root)

    monkeypatch.setattr(prepare, "prepare_scene", fake_prepare)
    rc, stdout, err = export(root, "--out", tmp_path / "out", "--preset", "fast", "--json")
    assert rc == 0, err
    assert calls == [(root, "lseg", "fast")]
    assert [p["name"] for p in json.loads(stdout)["parts"]][:2] == ["chair_0", "chair_1"]


def test_export_bad_scene(export, tmp_path):
    rc, _, err = export(tmp_path / "missing", "--out", tmp_path / "out")
    assert rc == 2 and str(tmp_path / "missing") in err
    assert not (tmp_path / "out").exists()
    rc, _, err = export(tmp_path, "--out", tmp_path / "o2", "--iterations", "0")
    assert rc == 2 and "--iterations" in err
