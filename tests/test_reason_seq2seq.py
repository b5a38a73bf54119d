"""The LSTM seq2seq parser: tokens, training on a handful of pairs, copying unseen concept words,
weights files, the shipped weights and the parser registry."""

import json

import numpy as np
import pytest

from reason_scenes import living_room, three_rooms

from clr3d_core.datagen.questions import generate_questions
from clr3d_core.errors import InputError
from clr3d_core.reason.parsers import get_parser, parse_question, parsers
from clr3d_core.reason.phrases import ParseError
from clr3d_core.reason.program import Program, ProgramError
from clr3d_core.reason.seq2seq import (Seq2SeqParser, load_parser, shipped_parser,
                                       shipped_parser_path)
from clr3d_core.reason.seq2seq_model import Seq2SeqConfig
from clr3d_core.reason.seq2seq_tokens import (STRUCTURAL_TOKENS, Vocabulary, copy_matches,
                                              program_tokens, question_tokens,
                                              tokens_to_program)
from clr3d_core.reason.seq2seq_train import (TrainConfig, exact_accuracy, make_example,
                                             substitute_concepts, train_parser)

TINY = Seq2SeqConfig(embed=32, hidden=64, dropout=0.0)

PAIRS = [
    ("How many chairs are there?", "COUNT(FILTER[chair]())"),
    ("Is there a cup on top of the table?",
     "EXIST_RELATION[on_top_of](FILTER[cup](), GET_INSTANCE(FILTER[table]()))"),
    ("What is on top of the coffee table?",
     "QUERY[category](GET_INSTANCE(RELATION[on_top_of](GET_INSTANCE(FILTER[coffee table]()))))"),
    ("How many rooms have beds?", "COUNT_ROOM(FILTER_ROOM[bed,has]())"),
    ("Is there a kitchen?", "EXIST_ROOM(FILTER_ROOM[kitchen,type]())"),
    ("Which is closer to the sofa, the tv or the bed?",
     "QUERY[category](RELATION_MORE[close](GET_INSTANCE(FILTER[tv]()), "
     "GET_INSTANCE(FILTER[bed]()), GET_INSTANCE(FILTER[sofa]())))"),
    ("Is the lamp larger than the bookshelf?",
     "LARGER_THAN(GET_INSTANCE(FILTER[lamp]()), GET_INSTANCE(FILTER[bookshelf]()))"),
    ("Are there more chairs than tables?",
     "LARGER_THAN(COUNT(FILTER[chair]()), COUNT(FILTER[table]()))"),
]


def _pairs(items=PAIRS):
    return [(q, Program.from_text(p)) for q, p in items]


# --- tokens -------------------------------------------------------------------------------------

def test_program_tokens_round_trip_every_generated_program():
    questions = (generate_questions(three_rooms(), np.random.default_rng(1))
                 + generate_questions(living_room(), np.random.default_rng(2)))
    assert len(questions) > 100
    for q in questions:
        tokens, concept = program_tokens(q.program)
        assert tokens_to_program(tokens).same_as(q.program)
        structural = [t for t, c in zip(tokens, concept) if not c]
        assert set(structural) <= set(STRUCTURAL_TOKENS)
        # every concept word can be copied from the question itself
        words = question_tokens(q.question)
        assert all(copy_matches(t, words) for t, c in zip(tokens, concept) if c), q.question


def test_program_tokens_shape_and_concepts():
    p = Program.from_text("COUNT_RELATION[close](FILTER[chair](), "
                          "GET_INSTANCE(FILTER[coffee table]()))")
    tokens, concept = program_tokens(p)
    assert " ".join(tokens) == ("COUNT_RELATION [ close ] ( FILTER [ chair ] ( ) GET_INSTANCE ( "
                                "FILTER [ coffee table ] ( ) ) )")
    assert [t for t, c in zip(tokens, concept) if c] == ["chair", "coffee", "table"]
    # room modes are structural, room words are concepts
    tokens, concept = program_tokens(Program.from_text("EXIST_ROOM(FILTER_ROOM[kitchen,type]())"))
    assert dict(zip(tokens, concept)) == {"EXIST_ROOM": False, "(": False, "FILTER_ROOM": False,
                                          "[": False, "kitchen": True, ",": False,
                                          "type": False, "]": False, ")": False}


def test_tokens_to_program_singularises_concepts_and_rejects_garbage():
    p = tokens_to_program("COUNT ( FILTER [ coffee tables ] ( ) )".split())
    assert p.same_as(Program.from_text("COUNT(FILTER[coffee table]())"))
    for bad in ("COUNT ( FILTER [ ] ( ) )", "COUNT ( FILTER [ chair ] ( )", "FOO ( )",
                "COUNT ( ) )", "FILTER_ROOM [ bed ] ( )", "COUNT [ chair ] ( )"):
        with pytest.raises(ProgramError):
            tokens_to_program(bad.split())


def test_question_tokens_and_vocabulary():
    assert question_tokens("Can you tell me what's on the coffee-table, please?") == \
        "what is on the coffee table , please".split()
    v = Vocabulary.build([["a", "b", "a"], ["c", "a", "b"]], min_count=2)
    assert v.words == ("<pad>", "<unk>", "a", "b")
    assert v.ids(["b", "zzz"]) == [3, 1]


def test_concept_substitution_keeps_number_and_program():
    words = question_tokens("Are there more coffee tables than chairs near the coffee table?")
    p = Program.from_text("LARGER_THAN(COUNT(FILTER[coffee table]()), COUNT(FILTER[chair]()))")
    new_words, new_p = substitute_concepts(words, p, {"coffee table": "glorp", "chair": "bix dat"})
    assert " ".join(new_words) == "are there more glorps than bix dats near the glorp"
    assert new_p.same_as(Program.from_text("LARGER_THAN(COUNT(FILTER[glorp]()), "
                                           "COUNT(FILTER[bix dat]()))"))


def test_example_targets_copy_positions():
    vocab = Vocabulary.build([question_tokens(q) for q, _ in PAIRS])
    ex = make_example(question_tokens("How many chairs are there?"),
                      Program.from_text("COUNT(FILTER[chair]())"), vocab)
    V = len(STRUCTURAL_TOKENS)
    # COUNT ( FILTER [ chair ] ( ) ) <eos>: "chair" is a copy of source position 2 ("chairs")
    assert ex.targets[4] == [V + 2] and ex.tok[5] == -1 and ex.copy_from[5] == [2]
    assert make_example(["how", "many"], Program.from_text("COUNT(FILTER[chair]())"),
                        vocab) is None


# --- training and decoding ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_parser():
    cfg = TrainConfig(epochs=150, batch_size=8, lr=1e-2, pseudo_concepts=0.0, unk_concepts=0.0,
                      unk_words=0.0, min_count=1, val_every=0, model=TINY, seed=0)
    return train_parser(_pairs(), cfg).parser


def test_tiny_model_overfits_a_handful_of_pairs(tiny_parser):
    wrong = [(q, str(tiny_parser(q))) for q, p in _pairs() if not tiny_parser(q).same_as(p)]
    assert wrong == []
    score = exact_accuracy(tiny_parser, [(q, p, None) for q, p in _pairs()])
    assert score["overall"] == 100.0 and score["failed"] == 0


def test_unseen_concept_words_are_copied():
    concepts = ["chair", "table", "lamp", "sofa", "bed", "cup", "coffee table", "trash can"]
    templates = [("How many {p} are there?", "COUNT(FILTER[{c}]())"),
                 ("Is there a {c}?", "EXIST(FILTER[{c}]())")]
    from clr3d_core.reason.lexicon import pluralize

    items = [(t.format(c=c, p=pluralize(c)), p.format(c=c)) for t, p in templates
             for c in concepts]
    cfg = TrainConfig(epochs=60, batch_size=16, lr=1e-2, pseudo_concepts=0.5, unk_concepts=0.3,
                      unk_words=0.0, min_count=1, val_every=0, model=TINY, seed=1)
    parser = train_parser(_pairs(items), cfg).parser
    for question, want in [("How many couches are there?", "COUNT(FILTER[couch]())"),
                           ("Is there a bedside table?", "EXIST(FILTER[bedside table]())"),
                           ("How many zorblats are there?", "COUNT(FILTER[zorblat]())")]:
        assert "couch" not in parser.source_vocab
        assert parser(question).same_as(Program.from_text(want)), (question, str(parser(question)))


def test_a_decode_that_is_no_program_is_a_parse_error_with_examples(tiny_parser):
    short = Seq2SeqParser(Seq2SeqConfig(embed=32, hidden=64, dropout=0.0, max_tokens=4),
                          tiny_parser.source_vocab, tiny_parser.net)
    with pytest.raises(ParseError) as err:
        short("Which is closer to the sofa, the tv or the bed?")
    assert "How many chairs are there?" in str(err.value)
    with pytest.raises(ParseError, match="empty"):
        tiny_parser("  ?! ")
    results = tiny_parser.parse_many(["", "How many chairs are there?"])
    assert isinstance(results[0], ParseError) and isinstance(results[1], Program)


# --- weights files ------------------------------------------------------------------------------

def test_save_load_round_trip_and_refusals(tiny_parser, tmp_path):
    path = tmp_path / "p.pt"
    weights, meta = tiny_parser.save(path, {"note": 1})
    with pytest.raises(InputError, match="already exists"):
        tiny_parser.save(path)
    loaded = load_parser(weights)
    assert loaded.meta["training"]["note"] == 1
    for q, _ in PAIRS:
        assert loaded(q).same_as(tiny_parser(q))

    # a .pt that is not a weights file
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    bad.with_suffix(".json").write_text(meta.read_text())
    with pytest.raises(InputError, match="bad.pt.*not a readable weights file"):
        load_parser(bad)
    # a .json of another kind
    other = json.loads(meta.read_text())
    other["format"] = "clr3d-pixel-encoder"
    (tmp_path / "o.pt").write_bytes(weights.read_bytes())
    (tmp_path / "o.json").write_text(json.dumps(other))
    with pytest.raises(InputError, match="o.json.*not a clr3d-seq2seq-parser file"):
        load_parser(tmp_path / "o.pt")
    # weights that do not match the network the .json describes
    wrong = json.loads(meta.read_text())
    wrong["config"]["hidden"] = 32
    (tmp_path / "m.pt").write_bytes(weights.read_bytes())
    (tmp_path / "m.json").write_text(json.dumps(wrong))
    with pytest.raises(InputError, match="m.pt.*do not match"):
        load_parser(tmp_path / "m.pt")
    # no .json beside the weights
    (tmp_path / "lone.pt").write_bytes(weights.read_bytes())
    with pytest.raises(InputError, match="lone.json.*not found"):
        load_parser(tmp_path / "lone.pt")


def test_weights_from_before_an_operator_was_added_still_load(tiny_parser, tmp_path):
    """Weights whose output tokens lack one of today's (EQUAL was added after the shipped
    parser was trained) are laid onto today's tokens by name and never produce the new one."""
    import torch

    from clr3d_core.reason.seq2seq_model import TOKEN_ID

    weights, meta = tiny_parser.save(tmp_path / "new.pt")
    state = torch.load(weights, weights_only=True)
    keep = [i for i, t in enumerate(STRUCTURAL_TOKENS) if t != "EQUAL"]
    for key in ("tgt_embed.weight", "vocab.weight", "vocab.bias"):
        state[key] = state[key][keep]
    old_meta = json.loads(meta.read_text())
    old_meta["output_tokens"] = [t for t in STRUCTURAL_TOKENS if t != "EQUAL"]
    torch.save(state, tmp_path / "old.pt")
    (tmp_path / "old.json").write_text(json.dumps(old_meta))
    old = load_parser(tmp_path / "old.pt")
    assert float(old.net.vocab.bias[TOKEN_ID["EQUAL"]]) == -1e4
    for q, _ in PAIRS:
        assert old(q).same_as(tiny_parser(q)), q

    old_meta["output_tokens"][TOKEN_ID["COUNT"]] = "TALLY"  # a token this version lacks
    (tmp_path / "old.json").write_text(json.dumps(old_meta))
    with pytest.raises(InputError, match="old.json.*does not have \\(TALLY\\)"):
        load_parser(tmp_path / "old.pt")


# --- shipped weights and the registry ------------------------------------------------------------

needs_shipped = pytest.mark.skipif(not shipped_parser_path().is_file(),
                                   reason="no shipped LSTM parser weights")


def test_registry_lists_lstm():
    assert {"grammar", "lstm"} <= set(parsers())


@needs_shipped
def test_shipped_weights_parse_generated_questions_exactly():
    parser = shipped_parser()
    qs = generate_questions(three_rooms(), np.random.default_rng(7))
    sample = [qs[i] for i in np.random.default_rng(0).choice(len(qs), 40, replace=False)]
    score = exact_accuracy(parser, [(q.question, q.program, q.family) for q in sample])
    assert score["overall"] >= 85.0, score
    for question, want in [("How many chairs are there?", "COUNT(FILTER[chair]())"),
                           ("How many couches are there?", "COUNT(FILTER[couch]())"),
                           ("Is there a mug on top of the table?",
                            "EXIST_RELATION[on_top_of](FILTER[mug](), "
                            "GET_INSTANCE(FILTER[table]()))")]:
        assert parser(question).same_as(Program.from_text(want)), question


@needs_shipped
def test_registry_parses_with_the_shipped_lstm():
    assert get_parser("lstm") is shipped_parser()
    assert parse_question("Is there a bed?", parser="lstm").same_as(
        Program.from_text("EXIST(FILTER[bed]())"))
