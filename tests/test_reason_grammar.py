"""The grammar parser: every template, hand-written paraphrases, open vocabulary, errors."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from reason_scenes import living_room, three_rooms

from clr3d_core.datagen.questions import TEMPLATES, generate_questions
from clr3d_core.errors import InputError
from clr3d_core.reason.grammar import normalize, parse
from clr3d_core.reason.phrases import ParseError
from clr3d_core.reason.program import Program

PARAPHRASES = Path(__file__).parent / "data" / "paraphrases.json"


@pytest.fixture(scope="module")
def generated():
    return (generate_questions(three_rooms(), np.random.default_rng(3))
            + generate_questions(living_room(), np.random.default_rng(4)))


def _parses_to(question: str, program: str) -> None:
    got = parse(question)
    assert got.same_as(Program.from_text(program)), got


def test_every_generated_question_parses_to_its_program(generated):
    assert len({q.template for q in generated}) >= 40
    wrong = [(q.question, str(parse(q.question)), str(q.program)) for q in generated
             if not parse(q.question).same_as(q.program)]
    assert wrong == []


def _paraphrases():
    data = json.loads(PARAPHRASES.read_text())
    groups = data["groups"] + data["heldout"]["groups"]
    return [(q, g["program"]) for g in groups for q in g["questions"]]


def test_paraphrase_set_is_large_and_covers_every_family():
    items = _paraphrases()
    assert len(items) >= 200
    ops = {s.op for _, p in items for s in Program.from_text(p).steps}
    # concept, counting, relation, comparison and room questions all appear
    assert {"QUERY", "COUNT", "EXIST_RELATION", "RELATION_MORE", "RELATION_MOST",
            "LARGER_THAN", "SMALLER_THAN", "COUNT_ROOM", "EXIST_ROOM"} <= ops


def test_paraphrases_parse_exactly_at_least_90_percent():
    items = _paraphrases()
    wrong = []
    for question, want in items:
        try:
            ok = parse(question).same_as(Program.from_text(want))
        except ParseError:
            ok = False
        if not ok:
            wrong.append(question)
    assert 1 - len(wrong) / len(items) >= 0.9, wrong


@pytest.mark.parametrize("question, concept", [
    ("How many teddy bears are there?", "teddy bear"),
    ("Is there a grand piano near the fireplace?", "grand piano"),
    ("How many potted plants are on top of the kitchen counter?", "potted plant"),
    ("Are there any shelves?", "shelf"),
    ("How many boxes are inside the wardrobe?", "box"),
    ("How many tv stands are there?", "tv stand"),
    ("Is there a lamp standing near the tv stand?", "tv stand"),
    ("How many tv stands are near the bed?", "tv stand"),
    ("How many chairs stand near the tv stand?", "tv stand"),
    ("What is on top of the tv stand?", "tv stand"),
    ("How many chests of drawers are there?", "chest of drawers"),
    ("Is there a chest of drawers?", "chest of drawers"),
    ("How many bureaus are there?", "bureau"),
])
def test_unseen_multi_word_concepts_are_open_slots(question, concept):
    p = parse(question)
    assert any(s.op == "FILTER" and s.args == (concept,) for s in p.steps)


def test_stand_after_a_plural_is_the_verb():
    want = Program.from_text("COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[bed]()))")
    assert parse("How many chairs stand near the bed?").same_as(want)
    assert parse("How many chairs standing near the bed are there?").same_as(want)


def test_right_nesting_of_relational_descriptions():
    p = parse("Is there a cup on the table close to the sofa?")
    assert p.same_as(Program.from_text(
        "EXIST_RELATION[on_top_of](FILTER[cup](), GET_INSTANCE(FILTER_RELATION[close]("
        "FILTER[table](), GET_INSTANCE(FILTER[sofa]()))))"))


def test_counting_rooms_of_a_type():
    want = Program.from_text("COUNT_ROOM(FILTER_ROOM[bedroom,type]())")
    for q in ("How many bedrooms are there?", "How many bedrooms does the house have?",
              "Count the bedrooms."):
        assert parse(q).same_as(want), q
    every = Program.from_text("COUNT_ROOM(FILTER_ROOM[room,type]())")
    for q in ("How many rooms are there?", "How many rooms does the house have?",
              "What is the number of rooms?", "How many rooms are in the house?",
              "How many rooms does the apartment have?"):
        assert parse(q).same_as(every), q
    assert parse("Is there a bedroom with a tv?").same_as(Program.from_text(
        "EXIST_ROOM(FILTER_ROOM[tv,has](FILTER_ROOM[bedroom,type]()))"))
    assert parse("Is there a room with a bed and a lamp?").same_as(Program.from_text(
        "EXIST_ROOM(FILTER_ROOM[lamp,has](FILTER_ROOM[bed,has]()))"))
    assert parse("How many rooms have beds?").same_as(
        Program.from_text("COUNT_ROOM(FILTER_ROOM[bed,has]())"))
    assert parse("How many beds are there?").steps[-1].op == "COUNT"


@pytest.mark.parametrize("question, program", [
    ("Which chair is closest to the table?",
     "QUERY[category](RELATION_MOST[close](FILTER[chair](), GET_INSTANCE(FILTER[table]())))"),
    ("Which is the farthest chair from the dresser?",
     "QUERY[category](RELATION_MOST[far](FILTER[chair](), GET_INSTANCE(FILTER[dresser]())))"),
    ("Which plant is the largest?", "QUERY[category](RELATION_MOST[large](FILTER[plant]()))"),
    ("What is the smallest thing on the table?",
     "QUERY[category](RELATION_MOST[small](RELATION[on_top_of](GET_INSTANCE("
     "FILTER[table]()))))"),
    ("What is the largest plant in the kitchen?",
     "QUERY[category](RELATION_MOST[large](FILTER[plant](GET_ROOM_INSTANCE("
     "FILTER_ROOM[kitchen,type]()))))"),
    ("Which of the chairs is the largest?",
     "QUERY[category](RELATION_MOST[large](FILTER[chair]()))"),
    ("Which is the smallest of the plants?",
     "QUERY[category](RELATION_MOST[small](FILTER[plant]()))"),
    ("How many chairs are around the table?",
     "COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[table]()))"),
    ("How many chairs surround the table?",
     "COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[table]()))"),
    ("Viewing the tv from the sofa, which chair is the leftmost?",
     "QUERY[category](RELATION_MOST[left](FILTER[chair](), GET_INSTANCE(FILTER[tv]()), "
     "GET_INSTANCE(FILTER[sofa]())))"),
    ("Which object is farthest from the dresser?",
     "QUERY[category](RELATION_MOST[far](GET_INSTANCE(FILTER[dresser]())))"),
])
def test_superlatives_among_one_kind_or_place(question, program):
    _parses_to(question, program)


def test_what_an_object_stands_on_is_the_closest_object_below_it():
    want = Program.from_text("QUERY[category](RELATION_MOST[close](RELATION[below]("
                             "GET_INSTANCE(FILTER[lamp]())), GET_INSTANCE(FILTER[lamp]())))")
    for q in ("What is the lamp on?", "What is the lamp standing on?",
              "What is the lamp on top of?"):
        assert parse(q).same_as(want), q


def test_room_types_versus_inside():
    assert parse("How many chairs are in the kitchen?").steps[0].op == "FILTER_ROOM"
    assert parse("How many chairs are in the dining room?").steps[0].args == ("dining room",
                                                                             "type")
    assert parse("How many books are in the bookshelf?").steps[-1].args == ("inside",)


def test_normalisation():
    assert normalize("  Can you tell me: what's ON the Table?? ") == "what is on the table"
    assert normalize("Is there a T.V. here?") == "is there a tv here"
    assert normalize("how many chairs r there pls") == "how many chairs are there please"
    assert parse("how many chairs r there").same_as(Program.from_text("COUNT(FILTER[chair]())"))


THE = "GET_INSTANCE(FILTER[{}]())".format


@pytest.mark.parametrize("question, program", [
    ("Is the tv closer to the sofa than the lamp?",
     f"EQUAL(RELATION_MORE[close]({THE('tv')}, {THE('lamp')}, {THE('sofa')}), {THE('tv')})"),
    ("Is the chair nearer to the table than the lamp is?",
     f"EQUAL(RELATION_MORE[close]({THE('chair')}, {THE('lamp')}, {THE('table')}), "
     f"{THE('chair')})"),
    ("Is the lamp farther from the bed than from the sofa?",
     f"EQUAL(RELATION_MORE[far]({THE('bed')}, {THE('sofa')}, {THE('lamp')}), {THE('bed')})"),
    ("Viewing the tv from the sofa, is the lamp more to the left than the chair?",
     f"EQUAL(RELATION_MORE[left]({THE('lamp')}, {THE('chair')}, {THE('tv')}, {THE('sofa')}), "
     f"{THE('lamp')})"),
    ("Are there as many chairs as tables?",
     "EQUAL(COUNT(FILTER[chair]()), COUNT(FILTER[table]()))"),
    ("Is the number of chairs the same as the number of tables?",
     "EQUAL(COUNT(FILTER[chair]()), COUNT(FILTER[table]()))"),
    ("Are there the same number of chairs and tables?",
     "EQUAL(COUNT(FILTER[chair]()), COUNT(FILTER[table]()))"),
    ("Are there as many chairs in the kitchen as in the bedroom?",
     "EQUAL(COUNT(FILTER[chair](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]()))), "
     "COUNT(FILTER[chair](GET_ROOM_INSTANCE(FILTER_ROOM[bedroom,type]()))))"),
    ("Are there more rooms with chairs than with beds?",
     "LARGER_THAN(COUNT_ROOM(FILTER_ROOM[chair,has]()), COUNT_ROOM(FILTER_ROOM[bed,has]()))"),
    ("Are there as many rooms with lamps as rooms with plants?",
     "EQUAL(COUNT_ROOM(FILTER_ROOM[lamp,has]()), COUNT_ROOM(FILTER_ROOM[plant,has]()))"),
    ("Is the largest object in the bedroom the bed?",
     "EQUAL(RELATION_MOST[large](GET_ROOM_INSTANCE(FILTER_ROOM[bedroom,type]())), "
     f"{THE('bed')})"),
    ("Is the tv the closest object to the sofa?",
     f"EQUAL(RELATION_MOST[close]({THE('sofa')}), {THE('tv')})"),
    # "a bed": the largest object is a bed exactly when it is the largest bed
    ("Is the biggest object a bed?",
     "EQUAL(RELATION_MOST[large](), RELATION_MOST[large](FILTER[bed]()))"),
    # a place after the second kind of a count comparison is where both are counted
    ("Are there more chairs than tables in the kitchen?",
     "LARGER_THAN(COUNT(FILTER[chair](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]()))), "
     "COUNT(FILTER[table](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]()))))"),
    ("How many rooms have neither a bed nor a sofa?",
     "COUNT_ROOM(FILTER_ROOM[sofa,lacks](FILTER_ROOM[bed,lacks]()))"),
    # a room inside a description is the object's room, not an object it is inside
    ("Is the lamp in the bedroom on the nightstand?",
     "EXIST_RELATION[on_top_of](FILTER[lamp](GET_ROOM_INSTANCE(FILTER_ROOM[bedroom,type]())), "
     "GET_INSTANCE(FILTER[nightstand]()))"),
    ("How many cups in the kitchen are on the table?",
     "COUNT_RELATION[on_top_of](FILTER[cup](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]())), "
     "GET_INSTANCE(FILTER[table]()))"),
])
def test_yes_no_comparisons_equal_counts_and_rooms_in_descriptions(question, program):
    _parses_to(question, program)


@pytest.mark.parametrize("question", [
    "What is to the left of the tv when viewed from the sofa?",
    "What is on the left of the tv, seen from the sofa?",
    "Standing at the sofa and facing the tv, what is on the left?",
    "Viewing the tv from the sofa, what is on the left?",
    "If you look at the tv from the sofa, what is on the left?",
    "Looking from the sofa towards the tv, what is on the left?",
    "Looking from the sofa at the tv, what is on the left?",
    "Viewing the tv from the sofa, what is on the left of the tv?",
    "Seen from the sofa, what is to the left of the tv?",
    "From the sofa, what is on the left hand side of the tv?",
    "Standing at the sofa, what is to the left of the tv?",
    "From the sofa, what is on the left when looking at the tv?",
])
def test_viewpoint_wordings(question):
    want = Program.from_text("QUERY[category](GET_INSTANCE(RELATION[left](GET_INSTANCE("
                             "FILTER[tv]()), GET_INSTANCE(FILTER[sofa]()))))")
    assert parse(question).same_as(want), parse(question)


@pytest.mark.parametrize("question, why", [
    ("", "empty"),
    ("Make me a sandwich.", "does not match"),
    ("Is there a lamp on the left?", "viewpoint"),
    ("Which is closer, the tv or the bed?", "needs an object"),
    ("What is the closest object?", "needs an object"),
    ("Is there no chair?", "negations"),
    ("Is there a chair or a table?", "one kind of object"),
    ("What colour is the table?", "colour is not something asked about"),
    ("What shape is the rug?", "shape is not something asked about"),
    ("What is the table made of?", "'table made of' is not the name of an object"),
    ("What is the dresser next to?", "'dresser next to' is not the name of an object"),
    ("What is the rug under?", "'rug under' is not the name of an object"),
    ("What type of room is this?", "'this' does not say which object"),
    ("How many objects are there?", "say which objects: name a kind"),
    ("Are there two chairs?", "numbers of objects are asked as"),
    ("Is there more than one plant?", "numbers of objects are asked as"),
    ("What is to the left of the dresser?", "viewpoint"),
    ("Which room has the most chairs?", "numbers of objects are asked as"),
    ("Is there a picture on the wall?", "the wall is part of the room"),
    ("How many windows are there?", "the window is part of the room"),
    ("Is the plant taller than the chair?", "sizes are compared as larger"),
    ("What is the tallest object?", "sizes are compared as larger"),
    ("What is on top of the largest table?", "a superlative is asked on its own"),
    ("Isn't there a chair?", "negations"),
    ("How many chairs are not in the kitchen?", "negations"),
    ("How big is the bed?", "compared, not measured"),
    ("How far is the lamp from the bed?", "compared, not measured"),
    ("What is the distance between the lamp and the bed?", "compared, not measured"),
    ("Is the lamp as big as the bed?", "equal sizes cannot be asked"),
    ("Is the lamp more to the left than the chair?", "viewpoint"),
    ("Are there more chairs or tables?", "counts are compared as"),
    ("Is there a chair in every room?", "questions about every room"),
    ("Do all rooms have a lamp?", "questions about every room"),
    ("How many cups are on tables?", "'cups on tables' is not the name of an object"),
    ("How many rooms have large beds?", "rooms are told apart by the kinds of object"),
    ("What is the second largest object?", "only the first is asked"),
    ("What is in front of the sofa?", "the relations CLR3D knows are on top of"),
    ("Is the cup empty?", "not by state ('empty')"),
    ("Is the door open?", "not by state ('open')"),
    ("How many chairs are red?", "not by colour ('red')"),
    ("Is there a red chair?", "not by colour ('red')"),
    ("Are there wooden chairs?", "not by material ('wooden')"),
    ("Is the sofa leather?", "not by material ('leather')"),
    ("Is the bed's pillow on the bed?", "possessives are not understood"),
    ("Is there exactly one lamp?", "numbers of objects are asked as"),
    ("What is the difference between the number of chairs and tables?",
     "numbers of objects are asked as"),
    ("What is in the corner?", "the corner of the room is a place, not an object"),
    ("What is the nearest object to me?", "'me' does not say which object"),
    ("Is there a rug behind the sofa?", "the relations CLR3D knows are on top of"),
    ("Viewing the tv from the sofa, is the lamp to the left of the bed?",
     "left and right are of the object looked at"),
    ("From the sofa, what is on the left?", "say what is looked at from there"),
    ("Where are the chairs?", "'where' is asked of one object"),
    ("How many legs does the table have?", "parts of objects ('legs') are not told apart"),
    ("How many drawers does the dresser have?", "parts of objects ('drawers')"),
    ("What are you seeing on the table?", "'you' does not say which object"),
    ("Are all the chairs?", "say what all of them are"),
    ("Is there a lamp in every bedroom?", "questions about every room"),
    ("Do all kitchens have a fridge?", "questions about every room"),
])
def test_unparseable_questions_get_a_clear_message_with_examples(question, why):
    with pytest.raises(ParseError) as err:
        parse(question)
    msg = str(err.value)
    assert why in msg and "How many chairs are there?" in msg
    assert isinstance(err.value, InputError)  # the CLI turns it into exit code 2


@pytest.mark.parametrize("question, program", [
    ("Show me the chairs.", "EXIST(FILTER[chair]())"),
    ("Highlight the bed", "EXIST(FILTER[bed]())"),
    ("Find the lamps on the table.",
     "EXIST_RELATION[on_top_of](FILTER[lamp](), GET_INSTANCE(FILTER[table]()))"),
    ("Show me the chair closest to the table",
     "QUERY[category](RELATION_MOST[close](FILTER[chair](), GET_INSTANCE(FILTER[table]())))"),
    ("Find the largest object in the kitchen",
     "QUERY[category](RELATION_MOST[large](GET_ROOM_INSTANCE(FILTER_ROOM[kitchen,type]())))"),
    ("Find the number of chairs", "COUNT(FILTER[chair]())"),
])
def test_commands_ask_whether_there_are_any_and_highlight_them(question, program):
    _parses_to(question, program)


@pytest.mark.parametrize("question, program", [
    ("Are all the chairs near the table?",
     "EQUAL(COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[table]())), "
     "COUNT(FILTER[chair]()))"),
    ("Are the chairs all near the table?",
     "EQUAL(COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[table]())), "
     "COUNT(FILTER[chair]()))"),
    ("Is every plant small?",
     "EQUAL(COUNT_RELATION[small](FILTER[plant]()), COUNT(FILTER[plant]()))"),
    ("Are all the books in the bedroom on the dresser?",
     "EQUAL(COUNT_RELATION[on_top_of](FILTER[book](GET_ROOM_INSTANCE(FILTER_ROOM[bedroom,type]"
     "())), GET_INSTANCE(FILTER[dresser]())), COUNT(FILTER[book](GET_ROOM_INSTANCE("
     "FILTER_ROOM[bedroom,type]()))))"),
])
def test_every_one_is_two_equal_counts(question, program):
    _parses_to(question, program)


@pytest.mark.parametrize("question, program", [
    ("Count everything on the desk.", "COUNT(RELATION[on_top_of](GET_INSTANCE(FILTER[desk]())))"),
    ("How many of the pictures are far from the sofa?",
     "COUNT_RELATION[far](FILTER[picture](), GET_INSTANCE(FILTER[sofa]()))"),
    ("Would you say the tv is smaller than the cabinet?",
     "SMALLER_THAN(GET_INSTANCE(FILTER[tv]()), GET_INSTANCE(FILTER[cabinet]()))"),
    ("Is it true that there are more desks compared to chairs?",
     "LARGER_THAN(COUNT(FILTER[desk]()), COUNT(FILTER[chair]()))"),
])
def test_everything_how_many_of_statements_and_compared_to(question, program):
    _parses_to(question, program)


def test_a_part_word_inside_an_object_name_is_not_a_part():
    assert parse("Is there a chest of drawers?").same_as(
        Program.from_text("EXIST(FILTER[chest of drawers]())"))


def test_viewpoint_side_of_the_target_is_the_plain_side():
    want = ("EXIST_RELATION[right](FILTER[lamp](), GET_INSTANCE(FILTER[nightstand]()), "
            "GET_INSTANCE(FILTER[bed]()))")
    for q in ("Viewing the nightstand from the bed, is the lamp to the right of the nightstand?",
              "Viewed from the bed, is the lamp to the right of the nightstand?",
              "Viewing the nightstand from the bed, is the lamp on the right?"):
        assert parse(q).same_as(Program.from_text(want)), (q, parse(q))


def _readme_questions() -> tuple[list[str], list[str]]:
    """The questions the README's "Asking questions" section says are read, and those it says
    are refused."""
    text = (Path(__file__).parents[1] / "README.md").read_text()
    section = text.split("## Asking questions", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and '"' in line]
    refused = section.split("What no operator answers", 1)[1]
    quoted = re.compile(r'"([^"]+)"')
    read = [q for line in rows for q in quoted.findall(line)]
    return read, [q for q in quoted.findall(refused) if q.endswith("?")]


def test_the_readme_questions_are_read_and_the_refused_ones_refused():
    read, refused = _readme_questions()
    assert len(read) >= 25 and len(refused) >= 4
    for question in read:
        parse(question)  # a ParseError fails the test, naming the question
    for question in refused:
        with pytest.raises(ParseError):
            parse(question)


def test_template_count_and_families():
    assert len(TEMPLATES) >= 40
    assert {t.family for t in TEMPLATES.values()} == {0, 1, 2, 3}
    assert {t.hops for t in TEMPLATES.values()} >= {0, 1, 2, 3}


def test_every_generator_concept_word_round_trips():
    from clr3d_core.datagen.questions import DEFAULT_VOCABULARY
    from clr3d_core.reason.lexicon import article, pluralize

    from clr3d_core.reason.lexicon import ROOM_WORDS

    assert not set(ROOM_WORDS) & set(DEFAULT_VOCABULARY)  # "is there a toilet" is an object
    for word in DEFAULT_VOCABULARY + ("wardrobe", "tv stand", "washing machine"):
        p = parse(f"How many {pluralize(word)} are there?")
        assert p.to_text() == f"COUNT(FILTER[{word}]())", word
        p = parse(f"Is there {article(word)} on top of the {word}?")
        assert [s.args for s in p.steps if s.op == "FILTER"] == [(word,), (word,)], word


def test_garbled_questions_never_raise_anything_but_parse_error():
    rng = np.random.default_rng(0)
    questions = [q for q, _ in _paraphrases()]
    words = sorted({w for q in questions for w in q.replace("?", "").split()})
    for _ in range(600):
        toks = questions[int(rng.integers(len(questions)))].split()
        for _ in range(int(rng.integers(1, 4))):
            k = int(rng.integers(len(toks)))
            toks[k:k + 1] = [] if rng.random() < 0.4 else [str(rng.choice(words))]
            if not toks:
                toks = [str(rng.choice(words))]
        try:
            parse(" ".join(toks))
        except ParseError:
            pass
