"""``clr3d render``: pictures of a prepared scene, the answer's highlight, refusing to overwrite."""

import json

import numpy as np
import pytest
from PIL import Image

from clr3d_core.cli.main import main

from prepared_fixture import make_prepared


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    root = tmp_path_factory.mktemp("render") / "scene"
    make_prepared(root)
    return root


def _run(capsys, *argv):
    rc = main(["render", *map(str, argv), "--features", "semantic", "--json"])
    out = capsys.readouterr()
    return rc, (json.loads(out.out) if rc == 0 else None), out.err


def test_question_renders_the_highlighted_answer(scene, tmp_path, capsys):
    out = tmp_path / "chairs.png"
    rc, r, err = _run(capsys, scene, "--question", "How many chairs are there?", "--out", out)
    assert rc == 0, err
    assert r["answer"] == "2" and sorted(r["highlight"]) == [0, 1] and r["mode"] == "highlight"
    assert r["out"] == str(out) and r["ms_render"] > 0 and r["view"] in range(4)
    assert r["legend"] == ["chair 0", "chair 1"]
    picture = np.asarray(Image.open(out))
    assert picture.shape[1] == 64 and picture.shape[0] > 48  # 64x48 frame + title + legend


def test_modes_views_and_orbits(scene, tmp_path, capsys):
    rc, r, err = _run(capsys, scene, "--mode", "instance", "--view", 2, "--size", "32x24",
                      "--out", tmp_path / "a.png")
    assert rc == 0, err
    assert r["view"] == 2 and r["size"] == [32, 24] and "answer" not in r
    assert Image.open(tmp_path / "a.png").size[0] == 32
    rc, r, err = _run(capsys, scene, "--orbit", "30,60", "--size", "48x32", "--mode", "room",
                      "--out", tmp_path / "b.png")
    assert rc == 0, err
    assert r["view"] is None and r["orbit"] == [30.0, 60.0] and r["legend"]
    rc, _, err = _run(capsys, scene, "--view", 9, "--out", tmp_path / "c.png")
    assert rc == 2 and "--view must lie in 0..3" in err
    rc, _, err = _run(capsys, scene, "--orbit", "north", "--out", tmp_path / "c.png")
    assert rc == 2 and "--orbit" in err
    rc, _, err = _run(capsys, scene, "--mode", "heatmap", "--out", tmp_path / "c.png")
    assert rc == 2 and "--concept" in err
    rc, _, err = _run(capsys, scene, "--size", "4x4", "--out", tmp_path / "c.png")
    assert rc == 2 and "--size" in err
    assert not (tmp_path / "c.png").exists()


def test_a_picture_about_nothing_in_particular_shows_the_most_instances(scene, tmp_path,
                                                                        capsys):
    from clr3d_core.prepare import load_prepared
    from clr3d_core.render import Camera, MeshRenderer, visible_counts
    from clr3d_core.scene import load_scene

    prepared = load_prepared(scene, "semantic")
    cameras = [Camera.from_frame(f) for f in load_scene(scene).frames]
    centres = np.array([i.center for i in prepared.instances])
    seen = visible_counts(MeshRenderer.from_prepared(prepared), cameras, centres,
                          np.array([i.id for i in prepared.instances]))
    assert seen[0] < seen.max()  # frame 0 is not the best picture of this scene
    rc, r, err = _run(capsys, scene, "--out", tmp_path / "plain.png")
    assert rc == 0, err
    assert r["mode"] == "colour" and seen[r["view"]] == seen.max()
    # an answer that highlights nothing is shown the same way
    rc, r, err = _run(capsys, scene, "--question", "Is there a bathtub?", "--out",
                      tmp_path / "none.png")
    assert rc == 0, err
    assert r["answer"] == "no" and r["highlight"] == [] and seen[r["view"]] == seen.max()


def test_an_existing_picture_is_kept_without_force(scene, tmp_path, capsys):
    out = tmp_path / "kept.png"
    out.write_bytes(b"not a png")
    rc, _, err = _run(capsys, scene, "--out", out)
    assert rc == 2 and "already exists" in err and "--force" in err
    assert out.read_bytes() == b"not a png"
    rc, r, err = _run(capsys, scene, "--out", out, "--force")
    assert rc == 0, err
    assert Image.open(out).size[0] == 64
    rc, _, err = _run(capsys, scene, "--out", tmp_path / "x.jpg")
    assert rc == 2 and ".png" in err


def test_concept_renders_its_heatmap_from_a_view_that_sees_it(scene, tmp_path, capsys):
    out = tmp_path / "sofa.png"
    rc, r, err = _run(capsys, scene, "--concept", "sofa", "--out", out)
    assert rc == 0, err
    assert r["mode"] == "heatmap" and r["concept"] == "sofa" and r["legend"] == ["low", "high"]
    # the chosen frame sees the sofa: its picture has heat-coloured (red/yellow) pixels
    picture = np.asarray(Image.open(out).convert("RGB")).astype(int)
    warm = (picture[..., 0] > 200) & (picture[..., 2] < 60)
    assert warm.sum() > 10


def test_concept_heat_without_a_field_marks_the_named_label(scene):
    from clr3d_core.prepare import load_prepared
    from clr3d_core.render.heat import concept_heat
    from clr3d_core.scene import load_scene

    prepared = load_prepared(scene, "semantic")
    heat = concept_heat(load_scene(scene), prepared, "Sofa")
    mesh = prepared.mesh
    sofa = np.asarray(mesh.concept) == list(mesh.concept_names).index("sofa")
    np.testing.assert_array_equal(heat, sofa.astype(np.float32))
    from clr3d_core.errors import InputError

    with pytest.raises(InputError, match="empty"):
        concept_heat(load_scene(scene), prepared, "  ")
