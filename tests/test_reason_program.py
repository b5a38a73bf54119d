"""Programs: JSON and text forms, canonical comparison, the validator's errors."""

import json

import pytest

from clr3d_core.reason.builder import ProgramBuilder
from clr3d_core.reason.operators import OPERATORS
from clr3d_core.reason.program import Program, ProgramError, Step

PAPER_OPERATORS = ("FILTER", "GET_INSTANCE", "QUERY", "COUNT", "EXIST", "GET_ROOM_INSTANCE",
                   "FILTER_ROOM", "COUNT_ROOM", "EXIST_ROOM", "RELATION", "FILTER_RELATION",
                   "EXIST_RELATION", "COUNT_RELATION", "RELATION_MORE", "RELATION_MOST",
                   "LARGER_THAN", "SMALLER_THAN")

TEXT = "COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[coffee table]()))"


def test_registry_has_every_paper_operator_with_a_doc():
    for name in PAPER_OPERATORS:
        assert name in OPERATORS and OPERATORS[name].doc


def test_text_form_round_trips_and_types():
    p = Program.from_text(TEXT)
    assert [s.op for s in p.steps] == ["FILTER", "FILTER", "GET_INSTANCE", "COUNT_RELATION"]
    assert p.steps[1].args == ("coffee table",)
    assert p.to_text() == TEXT
    assert p.validate() == ["objects", "objects", "object", "number"]


def test_json_form_round_trips_through_json_text():
    p = Program.from_text(TEXT)
    back = Program.from_dict(json.loads(json.dumps(p.to_dict())))
    assert back == p and back.same_as(p)
    assert p.to_dict()["format"] == "clr3d-program"


def test_canonical_ignores_step_order_and_unused_steps():
    a = Program.from_text(TEXT)
    b = Program((Step("FILTER", (), ("coffee table",)), Step("GET_INSTANCE", (0,)),
                 Step("FILTER", (), ("lamp",)),  # unused
                 Step("FILTER", (), ("chair",)), Step("COUNT_RELATION", (3, 1), ("close",))))
    assert a.same_as(b)
    assert not a.same_as(Program.from_text(TEXT.replace("close", "far")))


def test_builder_folds_exist_and_count_of_a_relation_filter():
    b = ProgramBuilder()
    table = b.unique(b.filter("Coffee_Table"))
    b.exist(b.relate("on_top_of", (table,), within=b.filter("cup")))
    p = b.build()
    assert p.to_text() == ("EXIST_RELATION[on_top_of](FILTER[cup](), "
                           "GET_INSTANCE(FILTER[coffee table]()))")


@pytest.mark.parametrize("text, message", [
    ("COUNT(FILTR[chair]())", "unknown operator"),
    ("COUNT(FILTER[chair](), FILTER[table]())", "inputs of type (objects, objects)"),
    ("EXIST_RELATION[next_to](FILTER[chair](), GET_INSTANCE(FILTER[table]()))",
     "is not a relation"),
    ("EXIST_RELATION[close](FILTER[chair](), FILTER[table]())", "(objects, object) expected"),
    ("EXIST_RELATION[between](FILTER[chair](), GET_INSTANCE(FILTER[table]()))",
     "(objects, object, object) expected"),
    ("QUERY[colour](GET_INSTANCE(FILTER[chair]()))", "category or room_type"),
    ("FILTER_ROOM[bed,sometimes]()", "has (rooms with"),
    ("FILTER[chair]()", "must end in an answer"),
    ("RELATION_MORE[inside](GET_INSTANCE(FILTER[a]()), GET_INSTANCE(FILTER[b]()))",
     "comparative"),
    ("COUNT", "inputs of type () where (objects) expected"),
])
def test_validator_names_the_step_and_the_problem(text, message):
    with pytest.raises(ProgramError) as err:
        Program.from_text(text).validate()
    assert message in str(err.value) and "step" in str(err.value)


def test_forward_reference_is_refused():
    p = Program((Step("COUNT", (1,)), Step("FILTER", (), ("chair",))))
    with pytest.raises(ProgramError, match="does not refer to an earlier step"):
        p.validate()


@pytest.mark.parametrize("obj, message", [
    ({"format": "other"}, "not a program"),
    ({"format": "clr3d-program", "version": 9, "steps": []}, "version 9"),
    ([], "non-empty list"),
    ([{"inputs": []}], "'op' string"),
    ([{"op": "FILTER", "inputs": ["0"], "args": ["x"]}], "step indices"),
    ([{"op": "FILTER", "inputs": [], "args": [3]}], "list of strings"),
])
def test_from_dict_rejects_malformed_json(obj, message):
    with pytest.raises(ProgramError, match=message):
        Program.from_dict(obj)


@pytest.mark.parametrize("text", ["count(FILTER[x]())", "COUNT(FILTER[x]()", "COUNT(FILTER[x"])
def test_text_reader_errors(text):
    with pytest.raises(ProgramError, match="program text"):
        Program.from_text(text)
