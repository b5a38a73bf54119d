"""Bias control of the question generator on a small generated dataset: flat answers per
template and per concept word, and a question-only model that cannot guess held-out scenes."""

from collections import Counter, defaultdict
from dataclasses import replace

import numpy as np
import pytest
from reason_scenes import three_rooms

from clr3d_core.datagen.config import HouseConfig
from clr3d_core.datagen.house import build_house
from clr3d_core.datagen.questions import (Question, QuestionConfig, answer_key,
                                          balance_answers, concept_slots, generate_questions,
                                          is_two_way, split_by_scene)
from clr3d_core.datagen.templates import Slots
from clr3d_core.datagen.templates_shapes import SIZE_PAIR_RATIO
from clr3d_core.reason.baselines import QTypeBaseline, accuracy_by_family
from clr3d_core.reason.builder import ProgramBuilder
from clr3d_core.reason.grammar import parse
from clr3d_core.reason.qa_lstm import QAConfig, QATrainConfig, train_qa_lstm
from clr3d_core.reason.sceneview import GroundTruthView

SCENES = 8
CAP = 0.6
"""Most share of one answer in a template (two or more answers) or concept group."""


@pytest.fixture(scope="module")
def generated():
    """Every question of 8 generated single rooms, before balancing."""
    out = []
    for seed in range(SCENES):
        gt = build_house(HouseConfig(level="single-room", seed=seed)).ground_truth
        out += generate_questions(gt, seed)
    return out


@pytest.fixture(scope="module")
def dataset(generated):
    return split_by_scene(balance_answers(generated, 0), seed=0)


def _shares(questions, key, answer):
    groups = defaultdict(Counter)
    for q in questions:
        for k in key(q):
            groups[k][answer(q)] += 1
    return {k: max(c.values()) / sum(c.values()) for k, c in groups.items()
            if sum(c.values()) >= 2}


def test_no_answer_dominates_a_template(dataset):
    n = Counter(q.template for q in dataset)
    shares = _shares(dataset, lambda q: [q.template], lambda q: q.answer)
    over = {t: round(s, 2) for t, s in shares.items()
            if s > CAP and len({q.answer for q in dataset if q.template == t}) > 1}
    assert not over, over
    assert len(n) >= 30 and sum(n.values()) >= 300


def test_no_concept_word_predicts_the_answer(dataset):
    shares = _shares(dataset, lambda q: [(q.template, k, w)
                                         for k, w in enumerate(concept_slots(q))],
                     answer_key)
    single = [k for k, s in shares.items() if s == 1.0]
    assert not single, single[:5]
    assert max(shares.values()) <= CAP + 1e-9


def test_balancing_is_needed_and_keeps_most_templates(generated, dataset):
    """The raw questions break the caps above (so those tests can fail); balancing keeps
    questions of nearly every template."""
    raw = _shares(generated, lambda q: [(q.template, k, w)
                                        for k, w in enumerate(concept_slots(q))], answer_key)
    assert max(raw.values()) == 1.0
    assert len({q.template for q in dataset}) >= len({q.template for q in generated}) - 3


def test_two_way_templates_are_kept_fewer_where_the_family_has_open_ones(generated):
    by_scene = defaultdict(list)
    for q in generated:
        by_scene[q.scene_id].append(q)
    for qs in by_scene.values():
        open_families = {q.family for q in qs if not is_two_way(q.program)}
        for tid, n in Counter(q.template for q in qs).items():
            q = next(q for q in qs if q.template == tid)
            if is_two_way(q.program) and q.family in open_families:
                assert n <= QuestionConfig().binary_per_template, tid
    assert any(q.template == "count" for q in generated)


def _slots(seed=0):
    return Slots(GroundTruthView(three_rooms()), np.random.default_rng(seed), (),
                 QuestionConfig().margins)


def test_foils_hold_the_relation_elsewhere_but_not_here():
    s = _slots()
    obj = {o.id: o for o in s.objects}
    bed, coffee_table, tv = obj[16], obj[3], obj[2]
    assert s.holders("on_top_of") == {"cup", "pillow"}
    assert s.foil_label("on_top_of", (bed,)) == "cup"           # a cup is on a table, not here
    assert s.foil_label("on_top_of", (coffee_table,)) == "pillow"
    # nothing is on the tv: asking would always be "no", so no subject is offered
    assert all(s.subject_label("on_top_of", (tv,), p) is None for p in (0.0, 1.0))
    labels = {s.subject_label("on_top_of", (bed,), 0.5) for _ in range(40)}
    assert labels == {"pillow", "cup"}


def test_size_comparisons_name_objects_of_similar_sizes():
    s = _slots()
    sofa = next(o for o in s.objects if o.label == "sofa")
    keep = s.similar_size(sofa, SIZE_PAIR_RATIO)
    names = {o.label for o in s.objects if keep(o)}
    assert "bed" in names and "cup" not in names and "book" not in names


def test_every_generated_question_still_parses(dataset):
    assert all(parse(q.question).same_as(q.program) for q in dataset)


SMALL = QATrainConfig(epochs=6, batch_size=16, lr=5e-3, min_count=1,
                      model=QAConfig(embed=16, hidden=32, dropout=0.1))


def _question_only(train, test):
    model, _ = train_qa_lstm(train, SMALL)
    return accuracy_by_family(test, model.predict_many([q.question for q in test]))["overall"]


def test_question_only_lstm_cannot_guess_held_out_scenes(dataset):
    train = [q for q in dataset if q.split == "train"]
    test = [q for q in dataset if q.split == "test"]
    assert len(test) >= 40
    assert _question_only(train, test) <= 40.0
    freq = QTypeBaseline("freq").fit(train)
    assert accuracy_by_family(test, [freq.predict(q) for q in test])["overall"] <= 40.0


def test_the_same_lstm_learns_answers_that_the_words_give_away(dataset):
    """Control: the model and training above do find a bias when there is one (answers that
    follow from the question's words), so the bound above measures the data, not the model."""
    def leaked(q):
        return replace(q, answer="yes" if len(concept_slots(q)[0]) % 2 else "no") \
            if concept_slots(q) else q
    train = [leaked(q) for q in dataset if q.split == "train"]
    test = [leaked(q) for q in dataset if q.split == "test"]
    assert _question_only(train, test) >= 60.0


def _q(text, answer, template, words, scene="s"):
    """A question about ``words``: "is there" for one, "which is larger" for two."""
    b = ProgramBuilder()
    nodes = [b.unique(b.filter(w)) for w in words]
    if len(nodes) == 2:
        b.query(b.more("large", nodes[0], nodes[1]))
    else:
        b.exist(b.filter(words[0]))
    return Question(text, b.build(), answer, 3 if len(nodes) == 2 else 0, template, scene)


def test_a_word_that_always_means_yes_is_cut_back():
    """Different texts, one word, one answer ("cup" is always on top of something): the
    concept groups keep one of them, whatever the texts."""
    biased = [_q(f"Is there a cup {i}?", "yes", "t", ["cup"]) for i in range(6)]
    mixed = [_q(f"Is there a bed {i}?", a, "t", ["bed"]) for i, a in enumerate("yes no no".split())]
    kept = balance_answers(biased + mixed, 0)
    assert sum(q.question.startswith("Is there a cup") for q in kept) == 1
    bed = [q.answer for q in kept if "bed" in q.question]
    assert bed and len(set(bed)) == len(bed)      # 1:1, or one question left


def test_which_of_two_answers_are_balanced_by_place():
    """ "Which is larger, the sofa or the X?" always answered "sofa" is "the first" every time:
    the place, not the word, is what is balanced."""
    qs = [_q(f"Which is larger, the sofa or the {w}?", "sofa", "which_larger", ["sofa", w])
          for w in ("cup", "book", "lamp", "vase")]
    assert {answer_key(q) for q in qs} == {"@0"}
    qs += [_q("Which is larger, the bed or the chair?", "chair", "which_larger", ["bed", "chair"])]
    assert answer_key(qs[-1]) == "@1"
    kept = balance_answers(qs, 0)
    assert sum(q.answer == "sofa" for q in kept) == 1
