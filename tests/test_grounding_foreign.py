"""Open-set rejection of typed words: a word for something outside the vocabulary names no label,
while every synonym still names its own (with the real MiniLM text model)."""

from __future__ import annotations

import numpy as np
import pytest

from clr3d_core.datagen.questions import DEFAULT_SYNONYMS
from clr3d_core.features.synonyms import synonym_pairs
from clr3d_core.grounding import Grounder, GroundingConfig, default_vocabulary
from clr3d_core.grounding.concepts import nearest_label
from clr3d_core.grounding.foreign import FOREIGN_WORDS, foreign_embeddings
from clr3d_core.prepare import PreparedView, ask
from clr3d_core.reason.sceneview import normalize_concept

from features_text_model import shared_text_encoder
from prepared_fixture import make_prepared

# Things outside the vocabulary, none of them in FOREIGN_WORDS: whether the rule carries over to
# words it was not written with.
UNSEEN_FOREIGN = ("giraffe", "puppy", "kitten", "parrot", "motorbike", "sandwich", "hamburger",
                  "pasta", "cello", "astronaut", "thunder", "tornado", "sneaker", "necklace",
                  "pencil", "dragon", "spaceship", "submarine", "umbrella", "castle",
                  "purple elephant", "red car", "banana bread", "snowman")


def _named(words, open_set: bool):
    enc = shared_text_encoder()
    vocab = default_vocabulary()
    labels = enc.encode(list(vocab))
    foreign = foreign_embeddings(enc.encode) if open_set else None
    out = {}
    for w in words:
        k = nearest_label(enc.encode([w])[0], labels, foreign=foreign)
        out[w] = vocab[k] if k >= 0 else None
    return out


def test_the_list_holds_no_label_and_no_synonym():
    words = {normalize_concept(w) for w in FOREIGN_WORDS}
    assert len(words) == len(FOREIGN_WORDS)
    assert not words & {normalize_concept(w) for w in default_vocabulary()}
    assert not words & {normalize_concept(s) for _, s in synonym_pairs()}
    assert not words & {normalize_concept(s) for s in DEFAULT_SYNONYMS.values()}
    assert not words & {normalize_concept(w) for w in UNSEEN_FOREIGN}


def test_every_synonym_names_what_it_named_without_the_list():
    words = sorted({s for _, s in synonym_pairs()} | set(DEFAULT_SYNONYMS.values()))
    assert _named(words, open_set=True) == _named(words, open_set=False)
    named = _named(words, open_set=True)
    assert named["couch"] == "sofa" and named["painting"] == "picture"
    assert named["wastebasket"] == "trash can" and named["houseplant"] == "plant"


def test_words_for_things_outside_the_vocabulary_name_nothing():
    before = _named(UNSEEN_FOREIGN, open_set=False)
    after = _named(UNSEEN_FOREIGN, open_set=True)
    # by similarity alone nearly every one names some label ("kitten" the sofa)
    assert sum(v is not None for v in before.values()) >= 0.8 * len(UNSEEN_FOREIGN)
    assert before["kitten"] == "sofa" and before["purple elephant"] == "chair"
    rejected = [w for w, v in after.items() if v is None]
    assert len(rejected) >= 0.9 * len(UNSEEN_FOREIGN), after


def test_nearest_label_rejects_a_word_nearer_a_foreign_word():
    e = np.eye(4, dtype=np.float32)
    labels = e[:2]
    word = (0.8 * e[0] + 0.6 * e[2]).astype(np.float32)        # 0.8 from label 0
    assert nearest_label(word, labels) == 0
    assert nearest_label(word, labels, foreign=e[3:4]) == 0     # foreign word at 0
    assert nearest_label(word, labels, foreign=e[2:3]) == 0     # 0.6 < 0.8
    closer = (0.6 * e[0] + 0.8 * e[2]).astype(np.float32)
    assert nearest_label(closer, labels, foreign=e[2:3]) == -1  # 0.8 >= 0.6
    assert nearest_label(closer, labels, min_similarity=0.7) == -1


def test_grounding_a_foreign_word_does_not_take_a_labels_voxels():
    enc = shared_text_encoder()
    labels = ["sofa", "chair", "plant", "wall", "floor"]
    t = enc.encode(labels)
    feats = np.repeat(t, 4, 0).astype(np.float32)
    sofa = np.arange(0, 4)
    g = Grounder(feats, enc.encode)
    np.testing.assert_array_equal(g.filter("couch"), sofa)
    assert g.ground("kitten").count == 0 and "sofa" in g.ground("kitten").competitors
    assert g.ground("kitten").names is None and g.ground("couch").names == "sofa"
    assert g.ground("sofa").names == "sofa"
    plain = Grounder(feats, enc.encode, cfg=GroundingConfig(open_set=False))
    np.testing.assert_array_equal(plain.filter("kitten"), sofa)  # what the list prevents


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    return make_prepared(tmp_path_factory.mktemp("foreign") / "scene")


def test_questions_about_foreign_things_find_none(prepared):
    view = PreparedView(prepared, embed=shared_text_encoder().encode)
    couches = ask(prepared, "How many couches are there?", view=view)
    assert couches.answer == "1" and couches.unnamed == ()
    kittens = ask(prepared, "How many kittens are there?", view=view)
    assert kittens.answer == "0" and kittens.unnamed == ("kitten",)
    assert kittens.to_dict()["unnamed"] == ["kitten"]
    on = ask(prepared, "Is the elephant on top of the table?", view=view)
    assert on.answer == "no" and on.unnamed == ("elephant",)   # the table is known
    assert ask(prepared, "Is there an elephant?", view=view).answer == "no"
    plain = PreparedView(prepared, embed=shared_text_encoder().encode, open_set=False)
    assert ask(prepared, "How many kittens are there?", view=plain).answer == "1"
    assert ask(prepared, "How many elephants are there?", view=plain).answer == "2"


def test_ask_command_says_which_words_it_does_not_know(prepared, capsys):
    from clr3d_core.cli import main as cli

    assert cli.main(["ask", str(prepared.root), "How many kittens are there?",
                     "--features", "semantic"]) == 0
    out = capsys.readouterr().out
    assert "A: 0" in out and "'kitten' is no concept CLR3D knows" in out


def test_places_the_generator_never_makes_name_no_room_type(prepared):
    from clr3d_core.datagen.catalog import ROOM_TYPES
    from clr3d_core.grounding.foreign import FOREIGN_ROOMS

    assert not set(FOREIGN_ROOMS) & set(ROOM_TYPES)
    view = PreparedView(prepared, embed=shared_text_encoder().encode)
    plain = PreparedView(prepared, embed=shared_text_encoder().encode, open_set=False)
    for word in ("garage", "corridor", "attic", "hallway"):
        # by similarity alone each names some room type ("garage" the generic "room" here)
        assert plain.named_room_type(word) is not None, word
        assert view.named_room_type(word) is None, word
    for word, room in (("bedroom", "bedroom"), ("master bedroom", "bedroom"),
                       ("restroom", "bathroom"), ("kitchenette", "kitchen"),
                       ("home office", "office"), ("family room", "living room")):
        assert view.named_room_type(word) == plain.named_room_type(word) == room, word
