"""Template bodies shared by several templates (clr3d_core.datagen.templates_shapes)."""

import numpy as np
import pytest

from reason_scenes import three_rooms

from clr3d_core.datagen.questions import QuestionConfig
from clr3d_core.datagen.templates import TEMPLATES, Slots, register
from clr3d_core.datagen.templates_shapes import (ask_text, between, in_room_type, in_room_with,
                                                 on_side, related_question, related_to_ref,
                                                 two_refs)
from clr3d_core.reason import GroundTruthView, execute
from clr3d_core.reason.executor import ExecutionError

FINAL = {"exist": ("EXIST", "EXIST_RELATION"), "count": ("COUNT", "COUNT_RELATION")}


def _slots(seed):
    return Slots(GroundTruthView(three_rooms()), np.random.default_rng(seed),
                 ("cup", "chair", "bathtub"), QuestionConfig().margins)


def test_ask_text_words_each_operator():
    assert ask_text("exist", "chair", "in the kitchen") == "Is there a chair in the kitchen?"
    assert ask_text("count", "chair", "in the kitchen") == "How many chairs are in the kitchen?"
    assert ask_text("count", None, "on top of the table") == \
        "How many objects are on top of the table?"
    assert ask_text("what", None, "inside the bookshelf") == "What is inside the bookshelf?"
    assert ask_text("exist", "lamp") == "Is there a lamp?"
    assert ask_text("count", "lamp", "on the left", prefix="Viewing the tv from the sofa, ") == \
        "Viewing the tv from the sofa, how many lamps are on the left?"


def test_related_question_differs_between_operators_only_in_the_answer_step():
    refs = (("the", "tv"), ("the", "sofa"))
    _, p_exist = related_question("exist", "left", refs, "lamp", "?")
    _, p_count = related_question("count", "left", refs, "lamp", "?")
    assert p_exist.steps[:-1] == p_count.steps[:-1]
    assert p_exist.steps[-1].op == "EXIST_RELATION" and p_count.steps[-1].op == "COUNT_RELATION"
    assert p_exist.steps[-1].inputs == p_count.steps[-1].inputs


@pytest.mark.parametrize("shape, args", [
    (in_room_type, (Slots.label,)),
    (in_room_with, (Slots.label,)),
    (on_side, ("left", 0.7)),
    (between, (0.6,)),
])
def test_exist_and_count_of_one_shape_draw_the_same_slots_and_agree(shape, args):
    """The same seed gives the same question in both forms; "yes" exactly when the count > 0."""
    view = GroundTruthView(three_rooms())
    agreed = 0
    for seed in range(40):
        got_e = shape(_slots(seed), "exist", *args)
        got_c = shape(_slots(seed), "count", *args)
        assert (got_e is None) == (got_c is None)
        if got_e is None:
            continue
        (t_e, p_e), (t_c, p_c) = got_e, got_c
        assert t_e.startswith(("Is there", "Viewing")) and "how many" in t_c.lower()
        assert p_e.steps[:-1] == p_c.steps[:-1]
        assert p_e.steps[-1].op in FINAL["exist"] and p_c.steps[-1].op in FINAL["count"]
        try:
            a_e, a_c = execute(p_e, view).answer, execute(p_c, view).answer
        except ExecutionError:  # an ambiguous description: the generator rejects it
            continue
        assert a_e == ("yes" if int(a_c) > 0 else "no")
        agreed += 1
    assert agreed > 0


def test_related_to_ref_what_and_definite_forms():
    view = GroundTruthView(three_rooms())
    answers = set()
    for seed in range(30):
        got = related_to_ref(_slots(seed), "what", "on_top_of", 0)
        if got is not None:
            text, program = got
            assert text.startswith("What is on top of the ")
            assert program.steps[-1].op == "QUERY"
            try:
                answers.add(execute(program, view).answer)
            except ExecutionError:  # nothing (or several things) on top: rejected
                pass
        got = related_to_ref(_slots(seed), "exist", "on_top_of", 0, 0.5, definite=True)
        if got is not None:
            assert got[0].startswith("Is the ")
    assert answers and answers <= {"cup", "pillow"}


def test_two_refs_gives_distinct_labels_outside_exclude():
    for seed in range(20):
        s = _slots(seed)
        exclude = (s.by_label["sofa"][0].id,)
        pair = two_refs(s, exclude)
        if pair is None:
            continue
        (r1, o1), (r2, o2) = pair
        assert o1.label != o2.label and exclude[0] not in (o1.id, o2.id)
        assert r1 == ("the", o1.label) and r2 == ("the", o2.label)


def test_register_binds_arguments_in_order():
    calls = []

    def body(s, *args):
        calls.append(args)
        return None

    ids = ["_test_variant_a", "_test_variant_b"]
    try:
        register(ids[0], 1, body, "left", 0.5, hops=1)
        register(ids[1], 1, body, "right", hops=2, min_rooms=2)
        assert list(TEMPLATES)[-2:] == ids
        a, b = TEMPLATES[ids[0]], TEMPLATES[ids[1]]
        assert (a.family, a.hops, a.min_rooms) == (1, 1, 1)
        assert (b.family, b.hops, b.min_rooms) == (1, 2, 2)
        a.fn(None), b.fn(None)
        assert calls == [("left", 0.5), ("right",)]
    finally:
        for i in ids:
            TEMPLATES.pop(i, None)


def test_shared_bodies_serve_both_template_modules():
    """The left/right and exist/count twins are registered from one body each."""
    for ids in (("count_view_left", "view_left"), ("count_between", "between_exist"),
                ("count_in_room_type", "exist_in_room_type"), ("what_on_top", "count_on_top")):
        assert all(i in TEMPLATES for i in ids)
    assert TEMPLATES["count_view_left"].family == 1 and TEMPLATES["view_left"].family == 2
