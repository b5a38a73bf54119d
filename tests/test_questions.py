"""The question generator: families, ambiguity control, balance, splits and questions.json."""

import json

import numpy as np
import pytest

from reason_scenes import living_room, three_rooms

from clr3d_core.datagen.questions import (Question, QuestionConfig, answer_entropy,
                                          balance_answers, generate_questions, read_questions,
                                          split_by_scene, unseen_concepts, write_questions)
from clr3d_core.errors import InputError, OutputExistsError
from clr3d_core.reason import GroundTruthView, execute
from clr3d_core.reason.grammar import parse
from clr3d_core.reason.relations import CONTACT_RELATIONS
from clr3d_core.scene.structures import GroundTruth


@pytest.fixture(scope="module")
def multi():
    return generate_questions(three_rooms(), np.random.default_rng(0))


def test_all_families_and_many_templates_on_a_multi_room_scene(multi):
    assert {q.family for q in multi} == {0, 1, 2, 3}
    assert len({q.template for q in multi}) >= 40
    assert {q.hops for q in multi} >= {0, 1, 2, 3}
    assert all(q.scene_id == "three-rooms" for q in multi)
    room_q = [q for q in multi if any(s.op in ("COUNT_ROOM", "EXIST_ROOM", "FILTER_ROOM")
                                      for s in q.program.steps)]
    assert room_q


def test_room_templates_are_skipped_on_single_rooms():
    qs = generate_questions(living_room(), 1)
    assert qs and not any(s.op == "FILTER_ROOM" for q in qs for s in q.program.steps)


def test_executor_on_ground_truth_answers_every_question(multi):
    view = GroundTruthView(three_rooms())
    assert all(execute(parse(q.question), view).answer == q.answer for q in multi)


def test_answers_are_clear_of_thresholds(multi):
    view = GroundTruthView(three_rooms())
    for q in multi:
        res = execute(q.program, view)
        if any(s.op.endswith("RELATION") or s.op.startswith("RELATION") for s in q.program.steps):
            contact = any(s.args and s.args[0] in CONTACT_RELATIONS for s in q.program.steps)
            assert res.margin >= (0.02 if contact else 0.1) - 1e-9, q.question


def test_plain_references_name_labels_that_occur_once(multi):
    counts = {}
    for o in three_rooms().objects:
        counts[o.label] = counts.get(o.label, 0) + 1
    plain = 0
    for q in multi:
        steps = q.program.steps
        for s in steps:
            if s.op == "GET_INSTANCE" and steps[s.inputs[0]].op == "FILTER" \
                    and not steps[s.inputs[0]].inputs:
                plain += 1
                assert counts[steps[s.inputs[0]].args[0]] == 1, q.question
    assert plain > 20


def test_same_seed_same_questions():
    a = generate_questions(three_rooms(), 7)
    b = generate_questions(three_rooms(), 7)
    assert [(q.question, q.answer) for q in a] == [(q.question, q.answer) for q in b]


def test_yes_no_templates_are_balanced_per_scene(multi):
    for tid, s in answer_entropy(multi).items():
        if s["answers"] == 2 and s["n"] >= 2:
            answers = [q.answer for q in multi if q.template == tid]
            assert abs(answers.count("yes") - answers.count("no")) <= 1, tid


def test_balance_answers_flattens_a_skewed_template():
    base = generate_questions(three_rooms(), 0, QuestionConfig(templates=("exist",),
                                                              per_template=1))[0]
    skewed = [Question(f"q{i}", base.program, "yes", 0, "exist", f"s{i}") for i in range(10)] + \
             [Question(f"r{i}", base.program, "no", 0, "exist", f"s{i}") for i in range(2)]
    kept = balance_answers(skewed, 0, max_ratio=1.0)
    answers = [q.answer for q in kept]
    assert answers.count("no") == 2 and answers.count("yes") <= 6
    before, after = answer_entropy(skewed)["exist"], answer_entropy(kept)["exist"]
    assert after["entropy"] > before["entropy"]


def test_balance_answers_caps_a_question_text_with_one_dominant_answer():
    base = generate_questions(three_rooms(), 0, QuestionConfig(templates=("exist",),
                                                              per_template=1))[0]
    always_no = [Question("Is the cup large?", base.program, "no", 0, "is_large", f"s{i}")
                 for i in range(8)]
    mixed = [Question("Is the bed large?", base.program, a, 0, "is_large", f"s{i}")
             for i, a in enumerate(["yes"] * 6 + ["no"] * 2)]
    # (another template, so that the per-template cap does not touch the bed's answers)
    once = [Question("Is the sofa large?", base.program, "yes", 0, "is_small", "s0")]
    kept = balance_answers(always_no + mixed + once, 0, max_ratio=1.0)
    texts = [q.question for q in kept]
    assert texts.count("Is the cup large?") == 0   # recurs with one answer only: dropped
    bed = [q.answer for q in kept if q.question == "Is the bed large?"]
    assert bed.count("yes") == bed.count("no") == 2
    assert texts.count("Is the sofa large?") == 1


def test_entropy_figures():
    p = generate_questions(three_rooms(), 0, QuestionConfig(templates=("exist",)))[0].program
    qs = [Question(str(i), p, a, 0, "t", "s") for i, a in enumerate("yes yes no no".split())]
    assert answer_entropy(qs)["t"]["entropy"] == pytest.approx(1.0)


def test_config_selects_families_and_validates():
    qs = generate_questions(three_rooms(), 0, QuestionConfig(families=(3,)))
    assert qs and {q.family for q in qs} == {3}
    qs = generate_questions(three_rooms(), 0, QuestionConfig(max_hops=1))
    assert max(q.hops for q in qs) <= 1
    with pytest.raises(InputError, match="unknown template"):
        QuestionConfig(templates=("nope",))
    with pytest.raises(InputError, match="family"):
        QuestionConfig(families=(7,))


def test_empty_scene_gives_no_questions():
    assert generate_questions(GroundTruth("empty", "single-room", (), ()), 0) == []


def test_questions_json_round_trip_and_no_overwrite(tmp_path, multi):
    path = write_questions(tmp_path / "questions.json", multi)
    raw = json.loads(path.read_text())
    assert isinstance(raw, list) and {"question", "program", "answer", "family", "template",
                                      "scene_id"} <= set(raw[0])
    back = read_questions(path)
    assert [(q.question, q.answer, q.family) for q in back] == \
        [(q.question, q.answer, q.family) for q in multi]
    assert all(a.program.same_as(b.program) for a, b in zip(back, multi))
    with pytest.raises(OutputExistsError):
        write_questions(path, multi)
    write_questions(path, multi[:3], overwrite=True)
    assert len(read_questions(path)) == 3


def test_read_questions_names_the_file_and_entry(tmp_path):
    bad = tmp_path / "questions.json"
    bad.write_text(json.dumps([{"question": "x", "program": {"steps": []}, "answer": "1",
                                "family": 1}]))
    with pytest.raises(InputError, match=r"questions.json: question 0"):
        read_questions(bad)
    with pytest.raises(InputError, match="not found"):
        read_questions(tmp_path / "missing.json")


def test_split_by_scene_keeps_scenes_whole(multi):
    qs = [Question(q.question, q.program, q.answer, q.family, q.template, f"scene{i % 10}")
          for i, q in enumerate(multi)]
    split = split_by_scene(qs, 0)
    by_scene = {}
    for q in split:
        by_scene.setdefault(q.scene_id, set()).add(q.split)
    assert all(len(s) == 1 for s in by_scene.values())
    counts = {name: sum(1 for s in by_scene.values() if name in s)
              for name in ("train", "val", "test")}
    assert counts == {"train": 7, "val": 1, "test": 2}


def test_unseen_concepts_split_uses_synonyms_never_seen_in_training(multi):
    qs = split_by_scene(multi, 0, ratios=(0, 0, 1))
    unseen = unseen_concepts(qs, {"sofa": "couch", "refrigerator": "fridge"})
    changed = [q for q in unseen if "couch" in q.question or "fridge" in q.question]
    assert changed and not any("sofa" in q.question for q in unseen)
    view = GroundTruthView(three_rooms(), aliases={"couch": "sofa", "fridge": "refrigerator"})
    for q in changed:
        assert execute(parse(q.question), view).answer == q.answer


def test_generated_houses_parse_and_answer_exactly():
    house = pytest.importorskip("clr3d_core.datagen.house")
    from clr3d_core.datagen.config import HouseConfig

    gt = house.build_house(HouseConfig(level="multi-room", seed=0)).ground_truth
    qs = generate_questions(gt, 0)
    assert len({q.template for q in qs}) >= 40
    view = GroundTruthView(gt)
    for q in qs:
        p = parse(q.question)
        assert p.same_as(q.program), q.question
        assert execute(p, view).answer == q.answer, q.question


def test_synonyms_are_new_words_and_longer_concepts_stay_whole():
    from clr3d_core.datagen.questions import DEFAULT_SYNONYMS, DEFAULT_VOCABULARY

    assert not set(DEFAULT_SYNONYMS.values()) & set(DEFAULT_VOCABULARY)
    p = parse("How many tv stands are close to the tv?")
    q = Question("How many tv stands are close to the tv?", p, "1", 1, "count_close", "s",
                 split="test")
    (out,) = unseen_concepts([q], {"tv": "television"})
    assert out.question == "How many tv stands are close to the television?"
    assert parse(out.question).same_as(out.program)


def test_objects_the_capture_hardly_saw_are_not_asked_about():
    from dataclasses import replace

    from clr3d_core.reason.sceneview import SEEN_FRAMES

    full = three_rooms()
    hidden = full.objects[0].label
    gt = replace(full, objects=tuple(
        replace(o, seen=SEEN_FRAMES / 2 if o.label == hidden else SEEN_FRAMES)
        for o in full.objects))
    view = GroundTruthView(gt)
    assert hidden not in {i.label for i in view.instances()}
    assert len(GroundTruthView(gt, min_seen=0.0).instances()) == len(full.objects)
    questions = generate_questions(gt, 0, QuestionConfig())
    assert questions and all(execute(q.program, view).answer == q.answer for q in questions)
    counts = [q for q in questions if q.program.steps[-1].op == "COUNT"
              and any(st.op == "FILTER" and st.args[:1] == (hidden,) for st in q.program.steps)]
    assert all(q.answer == "0" for q in counts)
