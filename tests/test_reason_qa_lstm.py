"""The "LSTM (question only)" baseline: training, prediction, weights files, shipped weights."""

import json
from dataclasses import dataclass

import numpy as np
import pytest

from clr3d_core.errors import InputError
from clr3d_core.reason.baselines import accuracy_by_family
from clr3d_core.reason.qa_lstm import (QAConfig, QATrainConfig, load_question_only_lstm,
                                       shipped_qa_lstm, shipped_qa_path, train_qa_lstm)


@dataclass(frozen=True)
class Q:
    question: str
    answer: str
    family: int
    template: str = "t"


# The answer follows from the wording alone: what the baseline can learn.
TRAIN = [Q(f"Is there a {c}?", "yes" if c in ("cup", "bed") else "no", 0)
         for c in ("cup", "bed", "sofa", "lamp")] + \
        [Q(f"How many {c}s are there?", str(n), 1) for c, n in (("chair", 3), ("table", 1))] + \
        [Q("What is on top of the table?", "cup", 2),
         Q("What is inside the bookshelf?", "book", 2)]

SMALL = QATrainConfig(epochs=60, batch_size=8, lr=1e-2, min_count=1,
                      model=QAConfig(embed=16, hidden=32, dropout=0.0))


@pytest.fixture(scope="module")
def trained():
    return train_qa_lstm(TRAIN, SMALL)


def test_overfits_questions_whose_answer_is_in_the_wording(trained):
    model, figures = trained
    assert [model.predict(q.question) for q in TRAIN] == [q.answer for q in TRAIN]
    assert set(model.answers) == {q.answer for q in TRAIN}
    assert figures["train_questions"] == len(TRAIN) and figures["answers"] == len(model.answers)
    acc = accuracy_by_family(TRAIN, model.predict_many([q.question for q in TRAIN]))
    assert acc["overall"] == 100.0 and set(acc) == {"concept", "counting", "relation",
                                                    "overall"}


def test_answers_only_from_the_training_answers(trained):
    model, _ = trained
    for q in ("Is there a giraffe?", "", "??", "How many rooms have zebras?"):
        assert model.predict(q) in model.answers


def test_val_selection_keeps_the_best_epoch():
    val = [Q("Is there a cup?", "yes", 0), Q("How many chairs are there?", "3", 1)]
    _, figures = train_qa_lstm(TRAIN, QATrainConfig(epochs=3, batch_size=8, lr=1e-2,
                                                    min_count=1, model=SMALL.model), val)
    accs = [h["val_accuracy"] for h in figures["history"]]
    assert len(accs) == 3
    assert figures["history"][figures["best_epoch"] - 1]["val_accuracy"] == max(accs)


def test_save_load_round_trip_and_refusals(trained, tmp_path):
    model, figures = trained
    weights, meta = model.save(tmp_path / "qa.pt", figures)
    loaded = load_question_only_lstm(weights)
    qs = [q.question for q in TRAIN]
    assert loaded.predict_many(qs) == model.predict_many(qs)
    assert loaded.answers == model.answers
    with pytest.raises(InputError, match="already exists"):
        model.save(weights)
    # one answer fewer in the .json: the head no longer matches the weights
    wrong = json.loads(meta.read_text())
    wrong["answers"] = wrong["answers"][:-1]
    (tmp_path / "w.pt").write_bytes(weights.read_bytes())
    (tmp_path / "w.json").write_text(json.dumps(wrong))
    with pytest.raises(InputError, match="w.pt.*do not match"):
        load_question_only_lstm(tmp_path / "w.pt")
    # parser weights are not baseline weights
    other = json.loads(meta.read_text())
    other["format"] = "clr3d-seq2seq-parser"
    (tmp_path / "o.pt").write_bytes(weights.read_bytes())
    (tmp_path / "o.json").write_text(json.dumps(other))
    with pytest.raises(InputError, match="not a clr3d-qa-lstm file"):
        load_question_only_lstm(tmp_path / "o.pt")
    (tmp_path / "junk.pt").write_bytes(np.arange(10).tobytes())
    (tmp_path / "junk.json").write_text(meta.read_text())
    with pytest.raises(InputError, match="junk.pt.*not a readable weights file"):
        load_question_only_lstm(tmp_path / "junk.pt")


def test_bad_training_input():
    with pytest.raises(InputError):
        train_qa_lstm([], SMALL)
    with pytest.raises(InputError):
        QATrainConfig(epochs=0)


@pytest.mark.skipif(not shipped_qa_path().is_file(), reason="no shipped question-only weights")
def test_shipped_weights_load_and_answer():
    model = shipped_qa_lstm()
    assert {"yes", "no", "0", "1"} <= set(model.answers)
    assert model.predict("Is there a chair?") in ("yes", "no")
    assert model.predict("How many chairs are there?").isdigit()
    assert model.meta["training"]["test_accuracy"]["LSTM (question only)"]["overall"] > 0
