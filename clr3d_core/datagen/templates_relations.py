"""Relation and comparison question templates; see :mod:`clr3d_core.datagen.templates`.

Importing this module registers them in :data:`~clr3d_core.datagen.templates.TEMPLATES`.
Relation questions have one to three hops ("Is there a cup on the table close to the sofa?");
comparisons compare counts, sizes, distances and left/right under a viewpoint.
"""

from __future__ import annotations

from ..reason.builder import ProgramBuilder
from ..reason.lexicon import article, pluralize
from ..reason.relations import RELATIONS
from .templates import (ANCHORED, Slots, as_question, ref_node, ref_text, room_of_type,
                        room_with, template)
from .templates_concepts import COMPARISON, RELATION, count_related, view_prefix, what_question


# --- relation -----------------------------------------------------------------------------------

def _rel_exist(s: Slots, hops: int, definite: bool = False):
    rel = str(s.pick(ANCHORED))
    got = s.ref(hops - 1)
    if got is None:
        return None
    ref, anchor = got
    a = s.related_label(rel, (anchor,)) if s.rng.random() < 0.5 else s.label()
    if a is None or (definite and a not in s.unique_labels):
        return None
    b = ProgramBuilder()
    b.exist(b.relate(rel, (ref_node(b, ref),), within=b.filter(a)))
    subject = f"the {a}" if definite else article(a)
    verb = "Is" if definite else "Is there"
    return as_question(b, f"{verb} {subject} {RELATIONS[rel].phrase} {ref_text(ref)}?")


@template("rel_exist_1hop", RELATION, hops=1)
def _rel_exist_1(s: Slots):
    return _rel_exist(s, 1)


@template("rel_exist_2hop", RELATION, hops=2)
def _rel_exist_2(s: Slots):
    return _rel_exist(s, 2)


@template("rel_exist_3hop", RELATION, hops=3)
def _rel_exist_3(s: Slots):
    return _rel_exist(s, 3)


@template("rel_is_1hop", RELATION, hops=1)
def _rel_is_1(s: Slots):
    return _rel_exist(s, 1, definite=True)


@template("rel_what_2hop", RELATION, hops=2)
def _rel_what_2(s: Slots):
    return what_question(s, str(s.pick(ANCHORED)), 1)


@template("rel_what_3hop", RELATION, hops=3)
def _rel_what_3(s: Slots):
    return what_question(s, str(s.pick(ANCHORED)), 2)


@template("rel_count_2hop", RELATION, hops=2)
def _rel_count_2(s: Slots):
    return count_related(s, str(s.pick(ANCHORED)), hops=1)


@template("between_exist", RELATION, hops=1)
def _between_exist(s: Slots):
    first = s.ref(0)
    if first is None:
        return None
    second = s.ref(0, exclude=(first[1].id,))
    if second is None:
        return None
    anchors = (first[1], second[1])
    a = s.related_label("between", anchors) if s.rng.random() < 0.6 else s.label()
    if a is None:
        return None
    b = ProgramBuilder()
    b.exist(b.relate("between", (ref_node(b, first[0]), ref_node(b, second[0])),
                     within=b.filter(a)))
    return as_question(b, f"Is there {article(a)} between {ref_text(first[0])} and "
                       f"{ref_text(second[0])}?")


def _view_exist(s: Slots, side: str):
    got = view_prefix(s)
    if got is None:
        return None
    (t, v), prefix = got
    anchors = (s.instance(t), s.instance(v))
    a = s.related_label(side, anchors) if s.rng.random() < 0.5 else s.label()
    if a is None:
        return None
    b = ProgramBuilder()
    b.exist(b.relate(side, (ref_node(b, t), ref_node(b, v)), within=b.filter(a)))
    return as_question(b, f"{prefix}is there {article(a)} on the {side}?")


@template("view_left", RELATION, hops=1)
def _view_left(s: Slots):
    return _view_exist(s, "left")


@template("view_right", RELATION, hops=1)
def _view_right(s: Slots):
    return _view_exist(s, "right")


def _is_size(s: Slots, size: str):
    a = s.unique_label()
    if a is None:
        return None
    b = ProgramBuilder()
    b.exist(b.relate(size, (), within=b.filter(a)))
    return as_question(b, f"Is the {a} {size}?")


@template("is_large", RELATION)
def _is_large(s: Slots):
    return _is_size(s, "large")


@template("is_small", RELATION)
def _is_small(s: Slots):
    return _is_size(s, "small")


def _most_anchored(s: Slots, rel: str, text: str):
    got = s.ref(0)
    if got is None:
        return None
    ref, _ = got
    b = ProgramBuilder()
    b.query(b.most(rel, (ref_node(b, ref),)))
    return as_question(b, text.format(ref_text(ref)))


@template("closest", RELATION, hops=1)
def _closest(s: Slots):
    return _most_anchored(s, "close", "What is the closest object to {}?")


@template("farthest", RELATION, hops=1)
def _farthest(s: Slots):
    return _most_anchored(s, "far", "What is the farthest object from {}?")


def _most_size(s: Slots, size: str):
    b = ProgramBuilder()
    b.query(b.most(size))
    return as_question(b, f"What is the {RELATIONS[size].superlative} object?")


@template("largest", RELATION)
def _largest(s: Slots):
    return _most_size(s, "large")


@template("smallest", RELATION)
def _smallest(s: Slots):
    return _most_size(s, "small")


@template("largest_in_room_type", RELATION, min_rooms=2)
def _largest_in_room_type(s: Slots):
    r = s.pick(s.room_types)
    if r is None:
        return None
    b = ProgramBuilder()
    b.query(b.most("large", within=room_of_type(b, r)))
    return as_question(b, f"What is the largest object in the {r}?")


def _most_view(s: Slots, side: str):
    got = view_prefix(s)
    if got is None:
        return None
    (t, v), prefix = got
    b = ProgramBuilder()
    b.query(b.most(side, (ref_node(b, t), ref_node(b, v))))
    return as_question(b, f"{prefix}what is the {RELATIONS[side].superlative} object?")


@template("leftmost", RELATION, hops=1)
def _leftmost(s: Slots):
    return _most_view(s, "left")


@template("rightmost", RELATION, hops=1)
def _rightmost(s: Slots):
    return _most_view(s, "right")


# --- comparison ---------------------------------------------------------------------------------

def _more_count(s: Slots, larger: bool):
    a, c = s.label(), s.any_label()
    if a == c:
        return None
    b = ProgramBuilder()
    x, y = b.count(b.filter(a)), b.count(b.filter(c))
    (b.larger if larger else b.smaller)(x, y)
    word = "more" if larger else "fewer"
    return as_question(b, f"Are there {word} {pluralize(a)} than {pluralize(c)}?")


@template("more", COMPARISON)
def _more(s: Slots):
    return _more_count(s, True)


@template("fewer", COMPARISON)
def _fewer(s: Slots):
    return _more_count(s, False)


@template("more_in_room_with", COMPARISON, min_rooms=2)
def _more_in_room_with(s: Slots):
    a, c = s.label(), s.single_room_label()
    if c is None or a == c:
        return None
    b = ProgramBuilder()
    x = b.count(b.filter(a, within=room_with(b, c)))
    y = b.count(b.filter(a, within=room_with(b, c, "lacks")))
    b.larger(x, y)
    return as_question(b, f"Are there more {pluralize(a)} in the room with the {c} than in the "
                          f"other rooms?")


@template("more_in_room_type", COMPARISON, min_rooms=2)
def _more_in_room_type(s: Slots):
    a, r1 = s.label(), s.pick(s.room_types)
    r2 = s.pick([r for r in s.room_types if r != r1])
    if r1 is None or r2 is None:
        return None
    b = ProgramBuilder()
    b.larger(b.count(b.filter(a, within=room_of_type(b, r1))),
             b.count(b.filter(a, within=room_of_type(b, r2))))
    return as_question(b, f"Are there more {pluralize(a)} in the {r1} than in the {r2}?")


def _two_refs(s: Slots, exclude: tuple[int, ...] = ()):
    first = s.ref(0, exclude)
    if first is None:
        return None
    second = s.ref(0, exclude + (first[1].id,))
    if second is None or second[1].label == first[1].label:
        return None
    return first[0], second[0]


def _which(s: Slots, rel: str, prefix: str = "", anchors: tuple = ()):
    ids = tuple(s.instance(r).id for r in anchors)
    pair = _two_refs(s, ids)
    if pair is None:
        return None
    b = ProgramBuilder()
    b.query(b.more(rel, ref_node(b, pair[0]), ref_node(b, pair[1]),
                   tuple(ref_node(b, r) for r in anchors)))
    comp = RELATIONS[rel].comparative
    lead = f"{prefix}which is {comp}" if prefix else f"Which is {comp}"
    if rel in ("close", "far"):
        lead += f" {ref_text(anchors[0])}"
    return as_question(b, f"{lead}, {ref_text(pair[0])} or {ref_text(pair[1])}?")


def _which_anchored(s: Slots, rel: str):
    got = s.ref(0)
    if got is None:
        return None
    return _which(s, rel, anchors=(got[0],))


@template("closer", COMPARISON, hops=1)
def _closer(s: Slots):
    return _which_anchored(s, "close")


@template("farther", COMPARISON, hops=1)
def _farther(s: Slots):
    return _which_anchored(s, "far")


@template("which_larger", COMPARISON)
def _which_larger(s: Slots):
    return _which(s, "large")


@template("which_smaller", COMPARISON)
def _which_smaller(s: Slots):
    return _which(s, "small")


def _is_bigger(s: Slots, larger: bool):
    pair = _two_refs(s)
    if pair is None:
        return None
    b = ProgramBuilder()
    x, y = ref_node(b, pair[0]), ref_node(b, pair[1])
    (b.larger if larger else b.smaller)(x, y)
    word = "larger" if larger else "smaller"
    return as_question(b, f"Is {ref_text(pair[0])} {word} than {ref_text(pair[1])}?")


@template("is_larger", COMPARISON)
def _is_larger(s: Slots):
    return _is_bigger(s, True)


@template("is_smaller", COMPARISON)
def _is_smaller(s: Slots):
    return _is_bigger(s, False)


def _more_side(s: Slots, side: str):
    got = view_prefix(s)
    if got is None:
        return None
    vp, prefix = got
    return _which(s, side, prefix, anchors=vp)


@template("more_left", COMPARISON, hops=1)
def _more_left(s: Slots):
    return _more_side(s, "left")


@template("more_right", COMPARISON, hops=1)
def _more_right(s: Slots):
    return _more_side(s, "right")
