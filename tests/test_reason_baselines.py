"""Q-type baselines and the parser registry."""

import pytest

from clr3d_core.datagen.questions import Question
from clr3d_core.errors import InputError
from clr3d_core.reason.baselines import QTypeBaseline, accuracy_by_family
from clr3d_core.reason.parsers import get_parser, parse_question, parsers, register_parser
from clr3d_core.reason.program import Program

P = Program.from_text("EXIST(FILTER[chair]())")


def q(template, family, answer):
    return Question("?", P, answer, family, template, "s")


TRAIN = [q("exist", 0, "yes")] * 3 + [q("exist", 0, "no")] + [q("count", 1, "2")] * 2 + \
    [q("count", 1, "3")]


def test_freq_answers_the_most_frequent_answer_of_the_type():
    b = QTypeBaseline("freq").fit(TRAIN)
    assert b.predict(q("exist", 0, "?")) == "yes"
    assert b.predict(q("count", 1, "?")) == "2"
    # an unseen template falls back to its family
    assert b.predict(q("count_rooms_have", 1, "?")) == "2"


def test_rand_answers_only_with_answers_seen_for_the_type():
    b = QTypeBaseline("rand", seed=1).fit(TRAIN)
    seen = {b.predict(q("exist", 0, "?")) for _ in range(50)}
    assert seen == {"yes", "no"}


def test_accuracy_by_family_in_percent():
    test = [q("exist", 0, "yes"), q("exist", 0, "no"), q("count", 1, "2")]
    acc = accuracy_by_family(test, ["yes", "yes", "2"])
    assert acc == {"concept": 50.0, "counting": 100.0, "overall": pytest.approx(200 / 3)}


def test_baseline_errors():
    with pytest.raises(InputError):
        QTypeBaseline("median")
    with pytest.raises(InputError):
        QTypeBaseline().fit([])


def test_parser_registry():
    assert "grammar" in parsers()
    assert parse_question("How many chairs are there?").to_text() == "COUNT(FILTER[chair]())"
    register_parser("test-fixed", lambda: (lambda text: P), "always the same program (test)")
    assert get_parser("test-fixed")("anything") is P
    with pytest.raises(InputError, match="registered: .*grammar"):
        get_parser("lstm-not-here")
