"""Concept and counting question templates; see :mod:`clr3d_core.datagen.templates`.

Importing this module registers them in :data:`~clr3d_core.datagen.templates.TEMPLATES` (the
relation and comparison templates are in :mod:`clr3d_core.datagen.templates_relations`).
Templates that need ``min_rooms=2`` ask about rooms ("How many rooms have beds?") and are used on
multi-room scenes and houses only.
"""

from __future__ import annotations

from .config import ROOM_TYPES
from ..reason.builder import ProgramBuilder
from ..reason.lexicon import article, pluralize
from ..reason.relations import RELATIONS
from .templates import (Slots, as_question, ref_node, ref_text, room_of_type,
                        room_with, template)

CONCEPT, COUNTING, RELATION, COMPARISON = range(4)


# --- concept ------------------------------------------------------------------------------------

@template("exist", CONCEPT)
def _exist(s: Slots):
    a = s.any_label()
    b = ProgramBuilder()
    b.exist(b.filter(a))
    return as_question(b, f"Is there {article(a)}?")


@template("exist_any", CONCEPT)
def _exist_any(s: Slots):
    a = s.any_label()
    b = ProgramBuilder()
    b.exist(b.filter(a))
    return as_question(b, f"Are there any {pluralize(a)}?")


@template("exist_room_type", CONCEPT, min_rooms=2)
def _exist_room_type(s: Slots):
    r = str(s.pick(ROOM_TYPES))
    b = ProgramBuilder()
    b.exist_rooms(b.rooms(r, "type"))
    return as_question(b, f"Is there {article(r)}?")


@template("exist_in_room_type", CONCEPT, min_rooms=2)
def _exist_in_room_type(s: Slots):
    a, r = s.any_label(), s.pick(s.room_types)
    if r is None:
        return None
    b = ProgramBuilder()
    b.exist(b.filter(a, within=room_of_type(b, r)))
    return as_question(b, f"Is there {article(a)} in the {r}?")


@template("exist_in_room_with", CONCEPT, min_rooms=2)
def _exist_in_room_with(s: Slots):
    a, c = s.any_label(), s.single_room_label()
    if c is None or a == c:
        return None
    b = ProgramBuilder()
    b.exist(b.filter(a, within=room_with(b, c)))
    return as_question(b, f"Is there {article(a)} in the room with the {c}?")


@template("room_with_has", CONCEPT, min_rooms=2)
def _room_with_has(s: Slots):
    a, c = s.any_label(), s.single_room_label()
    if c is None or a == c:
        return None
    b = ProgramBuilder()
    b.exist(b.filter(a, within=room_with(b, c)))
    return as_question(b, f"Does the room with the {c} have {article(a)}?")


def what_question(s: Slots, rel: str, hops: int):
    got = s.ref(hops)
    if got is None:
        return None
    ref, _ = got
    b = ProgramBuilder()
    b.query(b.unique(b.relate(rel, (ref_node(b, ref),))))
    return as_question(b, f"What is {RELATIONS[rel].phrase} {ref_text(ref)}?")


@template("what_on_top", CONCEPT, hops=1)
def _what_on_top(s: Slots):
    return what_question(s, "on_top_of", 0)


@template("what_inside", CONCEPT, hops=1)
def _what_inside(s: Slots):
    return what_question(s, "inside", 0)


@template("room_type_of", CONCEPT, min_rooms=2)
def _room_type_of(s: Slots):
    a = s.unique_label()
    if a is None:
        return None
    b = ProgramBuilder()
    b.query(b.unique(b.filter(a)), "room_type")
    return as_question(b, f"What type of room is the {a} in?")


def _exist_size(s: Slots, size: str):
    a = s.label()
    b = ProgramBuilder()
    b.exist(b.relate(size, (), within=b.filter(a)))
    return as_question(b, f"Is there {article(size + ' ' + a)}?")


@template("exist_large", CONCEPT)
def _exist_large(s: Slots):
    return _exist_size(s, "large")


@template("exist_small", CONCEPT)
def _exist_small(s: Slots):
    return _exist_size(s, "small")


# --- counting -----------------------------------------------------------------------------------

@template("count", COUNTING)
def _count(s: Slots):
    a = s.any_label()
    b = ProgramBuilder()
    b.count(b.filter(a))
    return as_question(b, f"How many {pluralize(a)} are there?")


@template("count_in_room_type", COUNTING, min_rooms=2)
def _count_in_room_type(s: Slots):
    a, r = s.label(), s.pick(s.room_types)
    if r is None:
        return None
    b = ProgramBuilder()
    b.count(b.filter(a, within=room_of_type(b, r)))
    return as_question(b, f"How many {pluralize(a)} are in the {r}?")


@template("count_in_room_with", COUNTING, min_rooms=2)
def _count_in_room_with(s: Slots):
    a, c = s.label(), s.single_room_label()
    if c is None or a == c:
        return None
    b = ProgramBuilder()
    b.count(b.filter(a, within=room_with(b, c)))
    return as_question(b, f"How many {pluralize(a)} are in the room with the {c}?")


@template("count_rooms_have", COUNTING, min_rooms=2)
def _count_rooms_have(s: Slots):
    a = s.any_label()
    b = ProgramBuilder()
    b.count_rooms(b.rooms(a, "has"))
    return as_question(b, f"How many rooms have {pluralize(a)}?")


@template("count_rooms_both", COUNTING, min_rooms=2)
def _count_rooms_both(s: Slots):
    a, c = s.label(), s.label()
    if a == c:
        return None
    b = ProgramBuilder()
    b.count_rooms(b.rooms(c, "has", within=b.rooms(a, "has")))
    return as_question(b, f"How many rooms have both {article(a)} and {article(c)}?")


@template("count_rooms_without", COUNTING, min_rooms=2)
def _count_rooms_without(s: Slots):
    a = s.label()
    b = ProgramBuilder()
    b.count_rooms(b.rooms(a, "lacks"))
    return as_question(b, f"How many rooms have no {pluralize(a)}?")


def _count_size(s: Slots, size: str):
    b = ProgramBuilder()
    b.count(b.relate(size))
    return as_question(b, f"How many {size} objects are there?")


@template("count_large", COUNTING)
def _count_large(s: Slots):
    return _count_size(s, "large")


@template("count_small", COUNTING)
def _count_small(s: Slots):
    return _count_size(s, "small")


def _count_objects_rel(s: Slots, rel: str):
    got = s.ref(0)
    if got is None:
        return None
    ref, _ = got
    b = ProgramBuilder()
    b.count(b.relate(rel, (ref_node(b, ref),)))
    return as_question(b, f"How many objects are {RELATIONS[rel].phrase} {ref_text(ref)}?")


@template("count_on_top", COUNTING, hops=1)
def _count_on_top(s: Slots):
    return _count_objects_rel(s, "on_top_of")


@template("count_inside", COUNTING, hops=1)
def _count_inside(s: Slots):
    return _count_objects_rel(s, "inside")


def count_related(s: Slots, rel: str, hops: int = 0):
    got = s.ref(hops)
    if got is None:
        return None
    ref, anchor = got
    a = s.related_label(rel, (anchor,)) if s.rng.random() < 0.7 else s.label()
    if a is None:
        return None
    b = ProgramBuilder()
    b.count(b.relate(rel, (ref_node(b, ref),), within=b.filter(a)))
    return as_question(b, f"How many {pluralize(a)} are {RELATIONS[rel].phrase} {ref_text(ref)}?")


@template("count_close", COUNTING, hops=1)
def _count_close(s: Slots):
    return count_related(s, "close")


@template("count_far", COUNTING, hops=1)
def _count_far(s: Slots):
    return count_related(s, "far")


def view_prefix(s: Slots):
    vp = s.viewpoint()
    if vp is None:
        return None
    return vp, f"Viewing {ref_text(vp[0])} from {ref_text(vp[1])}, "


def _count_view(s: Slots, side: str):
    got = view_prefix(s)
    if got is None:
        return None
    (t, v), prefix = got
    anchors = (s.instance(t), s.instance(v))
    a = s.related_label(side, anchors) if s.rng.random() < 0.7 else s.label()
    if a is None:
        return None
    b = ProgramBuilder()
    b.count(b.relate(side, (ref_node(b, t), ref_node(b, v)), within=b.filter(a)))
    return as_question(b, f"{prefix}how many {pluralize(a)} are on the {side}?")


@template("count_view_left", COUNTING, hops=1)
def _count_view_left(s: Slots):
    return _count_view(s, "left")


@template("count_view_right", COUNTING, hops=1)
def _count_view_right(s: Slots):
    return _count_view(s, "right")


@template("count_between", COUNTING, hops=1)
def _count_between(s: Slots):
    first = s.ref(0)
    if first is None:
        return None
    second = s.ref(0, exclude=(first[1].id,))
    if second is None:
        return None
    b = ProgramBuilder()
    b.count(b.relate("between", (ref_node(b, first[0]), ref_node(b, second[0]))))
    return as_question(b, f"How many objects are between {ref_text(first[0])} and "
                       f"{ref_text(second[0])}?")
