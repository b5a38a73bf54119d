"""scene.json <-> GroundTruth, semantic.json, questions.json beside a scene."""

from __future__ import annotations

import json
import pytest

from clr3d_core.errors import SceneError
from clr3d_core.scene import load_scene
from clr3d_core.scene.ground_truth import (ground_truth_to_dict, read_ground_truth,
                                           read_semantic_json, write_ground_truth,
                                           write_semantic_json)


def test_ground_truth_round_trip(tmp_path, sample_ground_truth):
    gt = sample_ground_truth
    write_ground_truth(tmp_path / "scene.json", gt)
    data = json.loads((tmp_path / "scene.json").read_text())
    assert data["format"] == "clr3d-scene" and data["up_axis"] == "z"
    assert data["mesh"] == "gt/mesh.ply"
    back = read_ground_truth(tmp_path / "scene.json", tmp_path)
    assert back.objects == gt.objects and back.structures == gt.structures
    assert back.rooms[0].floor_polygon == ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0))
    assert back.mesh_path == (tmp_path / "gt" / "mesh.ply").resolve()
    assert (back.scene_id, back.level, back.seed) == ("house_0001", "easy", 7)
    assert ground_truth_to_dict(back, root=tmp_path)["mesh"] == "gt/mesh.ply"
    assert back.labels() == {5: "bed", 6: "pillow", 1: "wall"}


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["objects"][1].update(id=5), "instance id 5 is used twice"),
    (lambda d: d["objects"][0].update(box_min=[3, 0, 0]), "exceeds box_max"),
    (lambda d: d["objects"][0].pop("label"), r"objects\[0\].label is missing"),
    (lambda d: d.update(mesh="../outside.ply"), "leaves the scene folder"),
    (lambda d: d["rooms"][0].update(floor_polygon=[[0, 0], [1, 1]]), "at least 3 points"),
    (lambda d: d.update(up_axis="x"), "up_axis"),
    (lambda d: d.update(version=9), "newer"),
])
def test_bad_ground_truth_is_refused(tiny_scene, sample_ground_truth, edit, message):
    root = tiny_scene(n=2, depth=False, semantic=False)
    data = ground_truth_to_dict(sample_ground_truth)
    edit(data)
    (root / "scene.json").write_text(json.dumps(data))
    with pytest.raises(SceneError, match=message) as err:
        load_scene(root)
    assert "scene.json" in str(err.value)


def test_semantic_json_and_questions_beside_a_scene(tiny_scene, sample_ground_truth):
    root = tiny_scene(n=2)
    write_ground_truth(root / "scene.json", sample_ground_truth)
    scene = load_scene(root)
    assert scene.ground_truth is not None and len(scene.ground_truth.objects) == 2
    assert scene.labels == {5: "bed", 6: "pillow", 1: "wall"}
    assert scene.questions_path is None
    write_semantic_json(root / "semantic.json", {7: "chair", 1: "wall"})
    assert json.loads((root / "semantic.json").read_text()) == {"1": "wall", "7": "chair"}
    (root / "questions.json").write_text("[]")
    scene = load_scene(root)
    assert scene.labels == {1: "wall", 7: "chair"}
    assert scene.questions_path == root.resolve() / "questions.json"


def test_settings_only_scene_json_has_no_ground_truth(tiny_scene):
    root = tiny_scene(n=2, depth=False, semantic=False)
    (root / "scene.json").write_text(json.dumps({"metric_scale": 1.0}))
    scene = load_scene(root)
    assert scene.ground_truth is None and scene.metric


def test_bad_semantic_json(tmp_path):
    (tmp_path / "semantic.json").write_text(json.dumps({"chair": "7"}))
    with pytest.raises(SceneError, match="not an integer instance id"):
        read_semantic_json(tmp_path / "semantic.json")
