"""``clr3d eval DATASET --bias``: per-template answer entropy and what a question-only guesser
gets right, on a tiny dataset whose questions.json is written here."""

import json

import numpy as np
import pytest
from reason_scenes import living_room, three_rooms

from clr3d_core.cli import main as cli
from clr3d_core.datagen.questions import generate_questions, write_questions
from clr3d_core.errors import InputError
from clr3d_core.eval.vqa import bias_report, format_bias


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from dataclasses import replace

    out = tmp_path_factory.mktemp("biasds")
    train = generate_questions(three_rooms(), np.random.default_rng(0))
    test = generate_questions(living_room(), np.random.default_rng(1))
    qs = [replace(q, split="train") for q in train] + [replace(q, split="test") for q in test]
    write_questions(out / "questions.json", qs)
    return out, train, test


def test_report_counts_every_template_and_its_answers(dataset):
    path, _, test = dataset
    r = bias_report(path, lstm=False)
    assert r["n_questions"] == len(test)
    assert set(r["templates"]) == {q.template for q in test}
    assert sum(t["n"] for t in r["templates"].values()) == len(test)
    for tid, t in r["templates"].items():
        answers = [q.answer for q in test if q.template == tid]
        assert t["answers"] == len(set(answers))
        assert t["top_share"] == pytest.approx(
            100 * max(answers.count(a) for a in answers) / len(answers), abs=0.1)
        assert 0.0 <= t["entropy"] <= t["max_entropy"] + 1e-9
        assert 0.0 <= t["Q-type (freq.)"] <= 100.0
    assert r["templates"]["exist"]["two_way"] and not r["templates"]["count"]["two_way"]
    assert 0 < r["overall"]["two_way_share"] < 100
    text = format_bias(r)
    assert "exist" in text and "two-way" in text


def test_report_with_the_shipped_lstm_and_the_command(dataset, capsys):
    path, _, _ = dataset
    rc = cli.main(["eval", str(path), "--bias", "--json"])
    r = json.loads(capsys.readouterr().out)
    assert rc == 0 and "LSTM (question only)" in r["overall"]
    assert all("LSTM (question only)" in t for t in r["templates"].values())
    rc = cli.main(["eval", str(path), "--bias", "--split", "val"])
    assert rc == 2 and "no questions of split 'val'" in capsys.readouterr().err


def test_missing_questions_are_refused(tmp_path):
    with pytest.raises(InputError, match="questions"):
        bias_report(tmp_path)
