"""Prepared scenes: the cache, open-vocabulary matching, ``ask`` and the ``prepare``/``ask``
commands, on the synthetic scene of ``prepared_fixture`` and on a tiny generated room."""

import json

import numpy as np
import pytest

from clr3d_core.cli import main as cli
from clr3d_core.prepare import PreparedView, ask, load_prepared, prepare_scene, prepared_dir
from clr3d_core.prepare.boxes import instance_boxes
from clr3d_core.prepare.rooms import infer_room_type
from clr3d_core.reason.phrases import ParseError
from clr3d_core.scene import load_scene
from features_text_model import HashTextEncoder
from prepared_fixture import make_prepared


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    return make_prepared(tmp_path_factory.mktemp("prep") / "scene")


@pytest.fixture(scope="module")
def view(prepared):
    return PreparedView(prepared)


def _run(capsys, *args):
    rc = cli.main(list(args))
    return rc, capsys.readouterr()


def test_cache_round_trip_keeps_every_array_and_table(prepared):
    again = load_prepared(prepared.root, "semantic")
    assert [i.label for i in again.instances] == ["chair", "chair", "table", "sofa", "tv"]
    assert [r.type for r in again.rooms] == ["room", "living room"]
    np.testing.assert_array_equal(again.mesh.instance, prepared.mesh.instance)
    np.testing.assert_array_equal(again.node_instance, prepared.node_instance)
    assert len(again.instance(3).points) == int((prepared.node_instance == 3).sum())
    assert load_prepared(prepared.root, "lseg") is None
    assert load_prepared(prepared.root, "semantic", method="dbscan") is None


def test_cache_round_trip_keeps_a_surface_height(tmp_path):
    from dataclasses import replace

    from clr3d_core.prepare.store import save_prepared
    from prepared_fixture import make_prepared

    p = make_prepared(tmp_path / "scene")
    table = p.instance(2)
    assert table.label == "table" and table.surface is None and table.top == table.box_max[2]
    lifted = replace(p, instances=tuple(replace(i, surface=0.7) if i.id == 2 else i
                                        for i in p.instances))
    save_prepared(lifted)
    again = load_prepared(p.root, "semantic")
    assert again.instance(2).surface == pytest.approx(0.7) and again.instance(2).top == 0.7
    assert again.instance(0).surface is None


def test_cache_is_stale_once_the_field_checkpoint_changes(tmp_path):
    p = make_prepared(tmp_path / "s")
    ckpt = p.root / ".clr3d" / "field" / "field.npz"
    ckpt.parent.mkdir(parents=True)
    ckpt.write_bytes(b"not the field it was built from")
    assert load_prepared(p.root, "semantic") is None


def test_unreadable_cache_is_ignored_not_trusted(tmp_path):
    p = make_prepared(tmp_path / "s")
    (prepared_dir(p.root, "semantic") / "prepared.npz").write_bytes(b"garbage")
    assert load_prepared(p.root, "semantic") is None


@pytest.mark.parametrize("question, answer, highlight", [
    ("How many chairs are there?", "2", {0, 1}),
    ("Is there a couch?", "yes", {3}),            # a synonym outside the vocabulary
    ("Is there a bed?", "no", set()),
    ("What is the largest object?", "sofa", {3}),
    ("Is there a tv in the living room?", "yes", {4}),
    ("How many rooms have chairs?", "1", set()),
])
def test_ask_answers_and_highlights(prepared, view, question, answer, highlight):
    a = ask(prepared, question, view=view)
    assert a.answer == answer
    assert set(a.highlight) == highlight
    assert a.trace and a.trace[-1].op == a.program.steps[-1].op
    assert a.ms >= 0


def test_a_question_about_a_missing_object_is_unknown_with_the_reason(prepared, view):
    a = ask(prepared, "What is on top of the bed?", view=view)
    assert a.answer == "unknown" and "none" in a.error


def test_an_unparseable_question_raises_with_examples(prepared, view):
    with pytest.raises(ParseError, match="look like"):
        ask(prepared, "Colourless green ideas sleep furiously?", view=view)


def test_vocabulary_words_name_only_themselves(prepared):
    # with a text model where every word is far from every other, only exact labels match
    v = PreparedView(prepared, embed=HashTextEncoder().encode)
    chair = prepared.instance(0)
    assert v.matches(chair, "chairs".rstrip("s"))
    assert not v.matches(chair, "table")
    assert not v.matches(prepared.instance(3), "couch")  # nothing is similar enough


def test_room_types_follow_the_objects_in_them():
    assert infer_room_type(["bed", "nightstand"]) == "bedroom"
    assert infer_room_type(["refrigerator", "counter"]) == "kitchen"
    assert infer_room_type([]) == "room"
    assert infer_room_type(["no such category"]) == "room"


def test_ask_command_json_and_text(prepared, capsys):
    rc, out = _run(capsys, "ask", str(prepared.root), "How many chairs are there?",
                   "--features", "semantic", "--json")
    assert rc == 0
    r = json.loads(out.out)
    assert r["answer"] == "2" and r["highlight"] == [0, 1]
    assert r["program"]["steps"][-1]["op"] == "COUNT"
    assert {"trace", "ms", "rooms"} <= set(r)
    rc, out = _run(capsys, "ask", str(prepared.root), "Is there a sofa?", "Is there a bed?",
                   "--features", "semantic")
    assert rc == 0 and "A: yes" in out.out and "A: no" in out.out


def test_ask_command_takes_questions_after_options(prepared, capsys):
    rc, out = _run(capsys, "ask", str(prepared.root), "--features", "semantic",
                   "How many chairs are there?", "--json", "Is there a sofa?")
    assert rc == 0
    assert [a["answer"] for a in json.loads(out.out)["answers"]] == ["2", "yes"]
    with pytest.raises(SystemExit) as exc:  # an unknown option is still refused
        cli.main(["ask", str(prepared.root), "--features", "semantic", "Is there a sofa?",
                  "--colour", "red"])
    assert exc.value.code == 2 and "unrecognized arguments: --colour red" in \
        capsys.readouterr().err
    with pytest.raises(SystemExit):  # and so is a word after the options of other commands
        cli.main(["info", str(prepared.root), "extra"])


def test_ask_command_bad_question_exits_2_with_examples(prepared, capsys):
    rc, out = _run(capsys, "ask", str(prepared.root), "Why?", "--features", "semantic")
    assert rc == 2 and "look like" in out.err


def test_ask_command_reads_a_questions_file_and_answers_past_a_bad_one(prepared, capsys,
                                                                      tmp_path):
    questions = tmp_path / "q.txt"
    questions.write_text("# the room\nHow many chairs are there?\n\nWhy?\nIs there a sofa?\n")
    rc, out = _run(capsys, "ask", str(prepared.root), "--file", str(questions), "--features",
                   "semantic", "--json")
    assert rc == 0
    answers = json.loads(out.out)["answers"]
    assert [a["answer"] for a in answers] == ["2", "unknown", "yes"]
    assert answers[1]["program"] is None and answers[1]["error"].startswith("not understood")
    rc, out = _run(capsys, "ask", str(prepared.root), "--file", str(tmp_path / "none.txt"),
                   "--features", "semantic")
    assert rc == 2 and "none.txt: questions file not found" in out.err
    rc, out = _run(capsys, "ask", str(prepared.root), "--examples", "--features", "semantic",
                   "--json")
    examples = json.loads(out.out)["answers"]
    assert rc == 0 and len(examples) >= 3 and not any(a["error"] for a in examples)
    questions.write_text("# nothing to ask\n")
    rc, out = _run(capsys, "ask", str(prepared.root), "--file", str(questions), "--features",
                   "semantic")
    assert rc == 2 and "no question" in out.err


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen") / "scene"
    assert cli.main(["generate", str(out), "--level", "single-room", "--seed", "5",
                     "--views", "8", "--size", "48x36"]) == 0
    return out


def test_prepare_a_generated_room_then_reuse_it(generated):
    scene = load_scene(generated)
    p = prepare_scene(scene, "semantic", iterations=0, voxel_size=0.08)
    assert p.instances and p.mesh.n_faces > 0
    # instance boxes are the contact-aware boxes of their voxels (prepare.boxes), one cell deep
    # for thin categories (a picture)
    from clr3d_core.prepare.build import thin_boxes, thin_categories
    from clr3d_core.segment.prior import default_prior

    boxes = instance_boxes(p.points, p.node_instance, p.voxel_size)
    thin = thin_categories(default_prior().at_voxel(p.voxel_size), p.voxel_size)
    thin_ids = [i.id for i in p.instances if i.label in thin]
    boxes.update(thin_boxes(boxes, thin_ids, p.voxel_size))
    for inst in p.instances:
        assert np.allclose(inst.box_min, boxes[inst.id][0])
        assert np.allclose(inst.box_max, boxes[inst.id][1])
        if inst.id not in thin_ids:
            assert np.allclose(inst.box_min, inst.points.min(axis=0))
    labelled = p.mesh.instance >= 0
    assert labelled.any() and (p.mesh.concept >= 0).mean() > 0.5
    # every instance's vertices lie near its box
    for inst in p.instances:
        v = p.mesh.vertices[p.mesh.instance == inst.id]
        if len(v):
            assert (v >= np.asarray(inst.box_min) - 2 * p.voxel_size).all()
            assert (v <= np.asarray(inst.box_max) + 2 * p.voxel_size).all()
    ckpt = scene.root / ".clr3d" / "field" / "field.npz"
    mtime = ckpt.stat().st_mtime_ns
    again = prepare_scene(scene, "semantic")
    assert ckpt.stat().st_mtime_ns == mtime  # nothing refitted
    assert [i.label for i in again.instances] == [i.label for i in p.instances]
    truth = {q["question"]: q["answer"] for q in json.loads(
        (generated / "questions.json").read_text())}
    counting = [q for q in truth if q.startswith("How many")]
    a = ask(again, counting[0])
    assert a.answer.isdigit() or a.answer == "unknown"


def test_prepare_command_describes_the_scene(generated, capsys):
    rc, out = _run(capsys, "prepare", str(generated), "--features", "semantic", "--json")
    assert rc == 0
    r = json.loads(out.out)
    assert r["instances"] and r["mesh"]["faces"] > 0
    assert r["output"].endswith("semantic")
