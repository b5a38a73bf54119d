"""Example questions written with a scene's own labels: all parse, all are answered."""

from reason_scenes import three_rooms

from clr3d_core.reason import GroundTruthView, execute
from clr3d_core.reason.examples import example_questions
from clr3d_core.reason.grammar import parse


def test_examples_of_a_scene_parse_and_are_answered_on_its_scene_graph():
    gt = three_rooms()
    questions = example_questions([o.label for o in gt.objects], [r.type for r in gt.rooms])
    view = GroundTruthView(gt)
    ops = set()
    for q in questions:
        program = parse(q)
        ops.update(s.op for s in program.steps)
        execute(program, view)  # raises on anything the scene cannot answer
    # counts, superlatives, comparisons, a viewpoint and room questions are all shown
    assert {"COUNT", "RELATION_MOST", "RELATION_MORE", "EQUAL", "LARGER_THAN", "COUNT_ROOM",
            "QUERY"} <= ops
    assert any(q.startswith("Viewing the tv from the sofa") for q in questions), questions
    assert "How many chairs are there?" in questions  # the most frequent label is counted
    assert any(q.startswith("Are all the chairs close to the") for q in questions), questions


def test_examples_leave_out_forms_the_scene_cannot_fill():
    assert example_questions([]) == []
    one = example_questions(["lamp"])
    assert one[0] == "How many lamps are there?" and all(parse(q) for q in one)
    assert not any("Which is larger" in q or "rooms" in q for q in one)


def test_examples_parse_for_any_mix_of_the_generator_labels():
    import random

    from clr3d_core.datagen.questions import DEFAULT_VOCABULARY

    rng = random.Random(0)
    words = list(DEFAULT_VOCABULARY) + ["tv stand", "washing machine", "chest of drawers"]
    for _ in range(100):
        labels = [rng.choice(words) for _ in range(rng.randint(1, 14))]
        for q in example_questions(labels, ["kitchen", "bedroom"][:rng.randint(1, 2)]):
            parse(q)  # a ParseError fails the test
