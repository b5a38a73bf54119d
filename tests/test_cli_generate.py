"""`generate_scene`, `clr3d generate / dataset / demo`: scene folders that load back."""

import dataclasses
import json

import numpy as np
import pytest
from PIL import Image

from clr3d_core.cli import main as cli
from clr3d_core.datagen.dataset import DatasetConfig, generate_dataset
from clr3d_core.datagen.splits import split_scenes
from clr3d_core.datagen.generate import GenerateConfig, generate_scene, parse_size
from clr3d_core.errors import Cancelled, InputError, OutputExistsError
from clr3d_core.jobs import CancelToken
from clr3d_core.scene import images, load_scene
from clr3d_core.scene.images import png16_to_depth

from test_datagen_capture import make_two_rooms


def without_pixels(objects):
    """Objects as the house builder made them (the capture adds what it saw of each)."""
    return tuple(dataclasses.replace(o, seen=None) for o in objects)

TINY = dict(views=10, width=48, height=48)


@pytest.fixture(scope="module")
def house():
    return make_two_rooms()


@pytest.fixture(scope="module")
def scene(tmp_path_factory, house):
    out = tmp_path_factory.mktemp("gen") / "scene"
    cfg = GenerateConfig(seed=3, preview=True, **TINY)
    return out, generate_scene(cfg, out, house=house), house


def test_generated_folder_loads_back(scene):
    out, result, house = scene
    assert result.frames == 10 and result.n_rooms == 2 and result.triangles == len(house.mesh.faces)
    data = load_scene(out)
    assert data.layout == "transforms" and len(data.frames) == 10
    assert data.has_poses and data.has_depth and data.has_semantic
    tj = json.loads((out / "transforms.json").read_text())
    gt = data.ground_truth
    assert gt is not None and gt.scene_id == house.ground_truth.scene_id
    assert all(o.seen is not None for o in gt.objects)  # what the capture saw of each
    assert without_pixels(gt.objects) == house.ground_truth.objects
    assert gt.structures == house.ground_truth.structures
    assert data.labels == house.ground_truth.labels()
    k = data.frames[0].intrinsics
    assert (k.width, k.height, k.fx, k.cx) == (48, 48, 24.0, 23.5)
    # every pose loads back as written and re-renders to the stored depth and ids
    from clr3d_core.datagen.raycast import RaycastRenderer

    r = RaycastRenderer(house.mesh, house.face_ids)
    for f, entry in zip(data.frames, tj["frames"]):
        assert f.capture_point == entry["capture_point"] >= 0
        assert abs(f.c2w[2, 3] - 1.5) < 1e-9
        view = r.render(f.c2w, k)
        depth = png16_to_depth(np.asarray(Image.open(f.depth_path)))
        assert np.abs(depth - view.depth).max() <= 0.0006
        assert np.array_equal(np.asarray(Image.open(f.semantic_path)), view.ids)
        assert np.array_equal(np.asarray(Image.open(f.image_path)), view.color)


def test_questions_are_written_and_answer_on_the_ground_truth(scene):
    from clr3d_core.datagen.questions import read_questions
    from clr3d_core.reason.executor import execute
    from clr3d_core.reason.sceneview import GroundTruthView

    out, result, _ = scene
    data = load_scene(out)
    assert data.questions_path is not None
    questions = read_questions(data.questions_path)
    assert len(questions) == result.questions > 0
    view = GroundTruthView(data.ground_truth)
    assert all(execute(q.program, view).answer == q.answer for q in questions)


def test_no_questions_when_not_asked(tmp_path, house):
    out = tmp_path / "s"
    generate_scene(GenerateConfig(seed=3, questions=False, **TINY), out, house=house)
    assert load_scene(out).questions_path is None


def test_ground_truth_mesh_keeps_face_order(scene):
    import trimesh

    out, _, house = scene
    mesh = trimesh.load(out / "gt" / "mesh.ply", process=False)
    assert len(mesh.faces) == len(house.mesh.faces)
    gt = load_scene(out).ground_truth
    assert gt.mesh_path is not None and gt.mesh_path.name == "mesh.ply"
    for o in (*gt.objects, *gt.structures):
        a, b = o.mesh_faces
        pts = mesh.vertices[mesh.faces[a:b]].reshape(-1, 3)
        assert np.all(pts >= np.asarray(o.box_min) - 1e-5)
        assert np.all(pts <= np.asarray(o.box_max) + 1e-5)


def test_previews_are_written(scene):
    out, result, _ = scene
    for name in ("floorplan.png", "views.png"):
        img = np.asarray(Image.open(out / "preview" / name))
        assert img.ndim == 3 and min(img.shape[:2]) > 100
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # not a blank picture
    assert {p.name for p in result.previews} == {"floorplan.png", "views.png"}


def test_existing_output_is_refused_unless_overwrite(tmp_path, house):
    out = tmp_path / "scene"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    cfg = GenerateConfig(**TINY)
    with pytest.raises(OutputExistsError):
        generate_scene(cfg, out, house=house)
    assert (out / "keep.txt").read_text() == "mine"
    generate_scene(cfg, out, house=house, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "transforms.json").is_file()


def test_same_seed_same_images(tmp_path, house):
    runs = []
    for i, seed in enumerate((4, 4, 5)):
        out = tmp_path / f"s{i}"
        generate_scene(GenerateConfig(seed=seed, **TINY), out, house=house)
        runs.append([(out / "images" / f"{j:05d}.png").read_bytes() for j in range(10)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_cancel_leaves_nothing(tmp_path, house):
    token = CancelToken()
    seen = []

    def progress(done, total, message=""):
        seen.append(done)
        if done >= 3:
            token.cancel()

    out = tmp_path / "scene"
    with pytest.raises(Cancelled):
        generate_scene(GenerateConfig(**TINY), out, progress, token, house=house)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []
    assert max(seen) == 3


def test_config_and_size_are_validated():
    assert parse_size("64x48") == (64, 48) and parse_size("32") == (32, 32)
    with pytest.raises(InputError):
        parse_size("64by48")
    with pytest.raises(InputError):
        GenerateConfig(level="castle")
    with pytest.raises(InputError):
        GenerateConfig(views=0)
    assert GenerateConfig(level="house").n_views == 600


def test_split_is_7_1_2_and_deterministic():
    ids = [f"s{i:02d}" for i in range(10)]
    a, b = split_scenes(ids, 0), split_scenes(list(reversed(ids)), 0)
    assert a == b
    assert [len(a[k]) for k in ("train", "val", "test")] == [7, 1, 2]
    assert sorted(sum(a.values(), [])) == ids
    assert split_scenes(ids, 1) != a


# ---------------------------------------------------------------- with the real house generator

@pytest.mark.parametrize("level", ["single-room", "multi-room", "house"])
def test_each_level_generates_and_loads(tmp_path, level):
    out = tmp_path / level
    rc = cli.main(["generate", str(out), "--level", level, "--seed", "1", "--views", "8",
                   "--size", "48x48", "--json"])
    assert rc == 0
    data = load_scene(out)
    assert len(data.frames) == 8
    # the same house and the same agent give back exactly what was written
    from clr3d_core.datagen.agent import Explorer
    from clr3d_core.datagen.config import HouseConfig
    from clr3d_core.datagen.house import build_house
    from clr3d_core.datagen.raycast import RaycastRenderer

    house = build_house(HouseConfig(level=level, seed=1))
    gt = data.ground_truth
    assert gt.level == level and gt.scene_id == house.ground_truth.scene_id
    assert without_pixels(gt.objects) == house.ground_truth.objects
    assert gt.rooms == house.ground_truth.rooms
    assert len(gt.rooms) >= (1 if level == "single-room" else 2)
    ex = Explorer(house, RaycastRenderer(house.mesh, house.face_ids), seed=1)
    poses = [p for p, _ in ex.views(8, data.frames[0].intrinsics)]
    for f, p in zip(data.frames, poses):
        assert np.allclose(f.c2w, p.c2w, atol=1e-9)
        assert f.capture_point == p.capture_point


def test_cli_generate_json_and_force(tmp_path, capsys):
    out = tmp_path / "scene"
    args = ["generate", str(out), "--seed", "2", "--views", "6", "--size", "32x32", "--json"]
    assert cli.main(args) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("seconds", "frames", "scene_id", "level", "n_objects", "n_rooms", "triangles",
                "path"):
        assert key in r
    assert r["frames"] == 6 and r["level"] == "single-room"
    assert cli.main(args) == 2
    assert str(out) in capsys.readouterr().err
    assert cli.main(args + ["--force"]) == 0


def test_dataset_splits_and_resumes(tmp_path):
    cfg = DatasetConfig(scenes=3, scene=GenerateConfig(seed=7, views=4, width=32, height=32))
    first = generate_dataset(cfg, tmp_path / "ds")
    assert first.generated == 3 and first.skipped == 0
    splits = json.loads((tmp_path / "ds" / "splits.json").read_text())
    assert sorted(sum(splits.values(), [])) == sorted(first.scene_ids)
    for sid in first.scene_ids:
        assert len(load_scene(tmp_path / "ds" / "scenes" / sid).frames) == 4
    again = generate_dataset(cfg, tmp_path / "ds")
    assert again.generated == 0 and again.skipped == 3
    assert json.loads((tmp_path / "ds" / "splits.json").read_text()) == splits
    other = DatasetConfig(scenes=3, scene=GenerateConfig(seed=8, views=4, width=32, height=32))
    with pytest.raises(OutputExistsError):
        generate_dataset(other, tmp_path / "ds")


def test_generated_objects_record_how_much_the_capture_saw_of_them(tmp_path):
    cfg = GenerateConfig(seed=3, views=4, width=32, height=32, questions=False)
    generate_scene(cfg, tmp_path / "s")
    scene = load_scene(tmp_path / "s")
    counts = {}
    for f in scene.frames:
        ids, n = np.unique(images.load_semantic(f), return_counts=True)
        for i, c in zip(ids, n):
            counts[int(i)] = counts.get(int(i), 0) + int(c)
    objects = scene.ground_truth.objects
    assert all(o.seen == round(counts.get(o.id, 0) / (32 * 32), 6) for o in objects)
    assert any(o.seen > 0 for o in objects)


def test_resumed_dataset_records_what_was_seen_and_refuses_other_render_settings(tmp_path):
    from clr3d_core.datagen.raycast import ShadingConfig

    base = GenerateConfig(seed=7, views=3, width=32, height=32, questions=False)
    generate_dataset(DatasetConfig(scenes=1, scene=base), tmp_path / "ds")
    record = json.loads((tmp_path / "ds" / "scenes" / "single-room-00007" /
                         "generator.json").read_text())
    assert record["shading"]["surface_detail"] == 0.0 and record["questions"] is None
    scene_json = tmp_path / "ds" / "scenes" / "single-room-00007" / "scene.json"
    data = json.loads(scene_json.read_text())
    seen = [o.pop("seen") for o in data["objects"]]
    scene_json.write_text(json.dumps(data))  # made before "seen" was recorded
    generate_dataset(DatasetConfig(scenes=1, scene=base), tmp_path / "ds")  # resumed
    assert [o["seen"] for o in json.loads(scene_json.read_text())["objects"]] == seen
    detailed = dataclasses.replace(base, shading=ShadingConfig(surface_detail=0.3))
    with pytest.raises(OutputExistsError, match="shading"):
        generate_dataset(DatasetConfig(scenes=1, scene=detailed), tmp_path / "ds")


def test_resumed_dataset_rewrites_stale_questions_and_keeps_current_ones(tmp_path):
    from clr3d_core.datagen.questions import QUESTIONS_VERSION, read_questions

    cfg = DatasetConfig(scenes=3, scene=GenerateConfig(seed=21, views=3, width=32, height=32))
    generate_dataset(cfg, tmp_path / "ds")
    scenes = tmp_path / "ds" / "scenes"
    stale, kept = scenes / "single-room-00021", scenes / "single-room-00022"
    fresh = read_questions(stale / "questions.json")
    (stale / "questions.json").write_text("[]")  # what an older generator left
    scene_json = json.loads((stale / "scene.json").read_text())
    seen = {o["id"]: o.pop("seen") for o in scene_json["objects"]}
    (stale / "scene.json").write_text(json.dumps(scene_json))  # ... before "seen" was kept
    record = json.loads((stale / "generator.json").read_text())
    (stale / "generator.json").write_text(json.dumps({**record, "questions": 0}))
    (scenes / "single-room-00023" / "generator.json").unlink()  # made before it was written
    before = (kept / "questions.json").stat().st_mtime_ns
    again = generate_dataset(cfg, tmp_path / "ds")
    assert again.skipped == 3
    assert (scenes / "single-room-00023" / "generator.json").is_file()
    assert read_questions(stale / "questions.json") == fresh
    counted = json.loads((stale / "scene.json").read_text())["objects"]
    assert {o["id"]: o["seen"] for o in counted} == seen  # recounted on the frames
    assert json.loads((stale / "generator.json").read_text())["questions"] == QUESTIONS_VERSION
    assert (kept / "questions.json").stat().st_mtime_ns == before
    merged = read_questions(tmp_path / "ds" / "questions.json")
    assert "single-room-00021" in {q.scene_id for q in merged}


def test_dataset_questions_carry_their_scene_split(tmp_path):
    from clr3d_core.datagen.questions import read_questions

    cfg = DatasetConfig(scenes=3, scene=GenerateConfig(seed=21, views=3, width=32, height=32))
    result = generate_dataset(cfg, tmp_path / "ds")
    splits = json.loads((tmp_path / "ds" / "splits.json").read_text())
    split_of = {sid: name for name, ids in splits.items() for sid in ids}
    questions = read_questions(tmp_path / "ds" / "questions.json")
    assert len(questions) == result.questions > 0
    assert {q.scene_id for q in questions} == set(result.scene_ids)
    assert all(q.split == split_of[q.scene_id] for q in questions)
    per_scene = sum(len(read_questions(tmp_path / "ds" / "scenes" / sid / "questions.json"))
                    for sid in result.scene_ids)
    assert len(questions) <= per_scene  # balancing over the dataset only removes questions
    unseen = read_questions(tmp_path / "ds" / "questions_unseen.json")
    assert len(unseen) == len(questions)
    assert [q.question for q in unseen if q.split != "test"] == \
        [q.question for q in questions if q.split != "test"]


def test_cli_dataset_json(tmp_path, capsys):
    out = tmp_path / "ds"
    args = ["dataset", str(out), "--scenes", "2", "--seed", "11", "--views", "3", "--size",
            "32x32", "--json"]
    assert cli.main(args) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["scenes"] == 2 and r["generated"] == 2 and r["frames"] == 6
    assert sum(r["splits"].values()) == 2
    assert sorted(p.name for p in (out / "scenes").iterdir()) == ["single-room-00011",
                                                                 "single-room-00012"]
    assert cli.main(args) == 0  # resumed: nothing to do
    assert json.loads(capsys.readouterr().out)["skipped"] == 2
