"""Concept and counting question templates; see :mod:`clr3d_core.datagen.templates`.

Importing this module registers them in :data:`~clr3d_core.datagen.templates.TEMPLATES` (the
relation and comparison templates are in :mod:`clr3d_core.datagen.templates_relations`; bodies
that both use are in :mod:`clr3d_core.datagen.templates_shapes`).
Templates that need ``min_rooms=2`` ask about rooms ("How many rooms have beds?") and are used on
multi-room scenes and houses only.
"""

from __future__ import annotations

from .config import ROOM_TYPES
from ..reason.builder import ProgramBuilder
from ..reason.lexicon import article, pluralize
from .templates import Slots, as_question, register, template
from .templates_shapes import (between, in_room_type, in_room_with, label_question, on_side,
                               related_question, related_to_ref)

CONCEPT, COUNTING, RELATION, COMPARISON = range(4)


# --- concept ------------------------------------------------------------------------------------

@template("exist", CONCEPT)
def _exist(s: Slots):
    a = s.any_label()
    return label_question("exist", a, f"Is there {article(a)}?")


@template("exist_any", CONCEPT)
def _exist_any(s: Slots):
    a = s.any_label()
    return label_question("exist", a, f"Are there any {pluralize(a)}?")


@template("exist_room_type", CONCEPT, min_rooms=2)
def _exist_room_type(s: Slots):
    r = str(s.pick(ROOM_TYPES))
    b = ProgramBuilder()
    b.exist_rooms(b.rooms(r, "type"))
    return as_question(b, f"Is there {article(r)}?")


register("exist_in_room_type", CONCEPT, in_room_type, "exist", Slots.any_label, min_rooms=2)
register("exist_in_room_with", CONCEPT, in_room_with, "exist", Slots.any_label, min_rooms=2)
register("room_with_has", CONCEPT, in_room_with, "exist", Slots.any_label, True, min_rooms=2)
register("what_on_top", CONCEPT, related_to_ref, "what", "on_top_of", 0, hops=1)
register("what_inside", CONCEPT, related_to_ref, "what", "inside", 0, hops=1)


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
    return related_question("exist", size, (), a, f"Is there {article(size + ' ' + a)}?")


register("exist_large", CONCEPT, _exist_size, "large")
register("exist_small", CONCEPT, _exist_size, "small")


# --- counting -----------------------------------------------------------------------------------

@template("count", COUNTING)
def _count(s: Slots):
    a = s.any_label()
    return label_question("count", a, f"How many {pluralize(a)} are there?")


register("count_in_room_type", COUNTING, in_room_type, "count", Slots.label, min_rooms=2)
register("count_in_room_with", COUNTING, in_room_with, "count", Slots.label, min_rooms=2)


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
    return related_question("count", size, (), None, f"How many {size} objects are there?")


register("count_large", COUNTING, _count_size, "large")
register("count_small", COUNTING, _count_size, "small")
register("count_on_top", COUNTING, related_to_ref, "count", "on_top_of", 0, hops=1)
register("count_inside", COUNTING, related_to_ref, "count", "inside", 0, hops=1)
register("count_close", COUNTING, related_to_ref, "count", "close", 0, 0.7, hops=1)
register("count_far", COUNTING, related_to_ref, "count", "far", 0, 0.7, hops=1)
register("count_view_left", COUNTING, on_side, "count", "left", 0.7, hops=1)
register("count_view_right", COUNTING, on_side, "count", "right", 0.7, hops=1)
register("count_between", COUNTING, between, "count", hops=1)
