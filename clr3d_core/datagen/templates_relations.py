"""Relation and comparison question templates; see :mod:`clr3d_core.datagen.templates`.

Importing this module registers them in :data:`~clr3d_core.datagen.templates.TEMPLATES`.
Relation questions have one to three hops ("Is there a cup on the table close to the sofa?");
comparisons compare counts, sizes, distances and left/right under a viewpoint.
"""

from __future__ import annotations

from ..reason.builder import ProgramBuilder
from ..reason.lexicon import pluralize
from ..reason.relations import RELATIONS
from .templates import (ANCHORED, Slots, as_question, ref_node, ref_text, register,
                        room_of_type, room_with, template)
from .templates_concepts import COMPARISON, RELATION
from .templates_shapes import (SIZE_PAIR_RATIO, between, most_question, on_side,
                               other_room_label, related_question, related_to_ref, two_refs,
                               view_prefix)


# --- relation -----------------------------------------------------------------------------------

def _anchored(s: Slots, op: str, hops: int, p_related: float | None = None,
              definite: bool = False):
    """:func:`related_to_ref` with a random anchored relation and a ``hops``-hop anchor."""
    return related_to_ref(s, op, str(s.pick(ANCHORED)), hops, p_related, definite)


register("rel_exist_1hop", RELATION, _anchored, "exist", 0, 0.5, hops=1)
register("rel_exist_2hop", RELATION, _anchored, "exist", 1, 0.5, hops=2)
register("rel_exist_3hop", RELATION, _anchored, "exist", 2, 0.5, hops=3)
register("rel_is_1hop", RELATION, _anchored, "exist", 0, 0.5, True, hops=1)
register("rel_what_2hop", RELATION, _anchored, "what", 1, hops=2)
register("rel_what_3hop", RELATION, _anchored, "what", 2, hops=3)
register("rel_count_2hop", RELATION, _anchored, "count", 1, 0.7, hops=2)
register("between_exist", RELATION, between, "exist", 0.6, hops=1)
register("view_left", RELATION, on_side, "exist", "left", 0.5, hops=1)
register("view_right", RELATION, on_side, "exist", "right", 0.5, hops=1)


def _is_size(s: Slots, size: str):
    a = s.unique_label()
    if a is None:
        return None
    return related_question("exist", size, (), a, f"Is the {a} {size}?")


register("is_large", RELATION, _is_size, "large")
register("is_small", RELATION, _is_size, "small")


def _most_anchored(s: Slots, rel: str, text: str):
    got = s.ref(0)
    if got is None:
        return None
    return most_question(rel, (got[0],), text.format(ref_text(got[0])))


register("closest", RELATION, _most_anchored, "close", "What is the closest object to {}?",
         hops=1)
register("farthest", RELATION, _most_anchored, "far", "What is the farthest object from {}?",
         hops=1)


def _most_size(s: Slots, size: str):
    return most_question(size, (), f"What is the {RELATIONS[size].superlative} object?")


register("largest", RELATION, _most_size, "large")
register("smallest", RELATION, _most_size, "small")


@template("largest_in_room_type", RELATION, min_rooms=2)
def _largest_in_room_type(s: Slots):
    r = s.pick(s.room_types)
    if r is None:
        return None
    return most_question("large", (), f"What is the largest object in the {r}?",
                         lambda b: room_of_type(b, r))


def _most_view(s: Slots, side: str):
    got = view_prefix(s)
    if got is None:
        return None
    vp, prefix = got
    return most_question(side, vp, f"{prefix}what is the {RELATIONS[side].superlative} object?")


register("leftmost", RELATION, _most_view, "left", hops=1)
register("rightmost", RELATION, _most_view, "right", hops=1)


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


register("more", COMPARISON, _more_count, True)
register("fewer", COMPARISON, _more_count, False)


@template("more_in_room_with", COMPARISON, min_rooms=2)
def _more_in_room_with(s: Slots):
    a = s.label()
    c = other_room_label(s, a)
    if c is None:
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


def _which(s: Slots, rel: str, prefix: str = "", anchors: tuple = ()):
    pair = two_refs(s, tuple(s.instance(r).id for r in anchors),
                    SIZE_PAIR_RATIO if rel in ("large", "small") else None)
    if pair is None:
        return None
    (r1, _), (r2, _) = pair
    b = ProgramBuilder()
    b.query(b.more(rel, ref_node(b, r1), ref_node(b, r2), tuple(ref_node(b, r) for r in anchors)))
    comp = RELATIONS[rel].comparative
    lead = f"{prefix}which is {comp}" if prefix else f"Which is {comp}"
    if rel in ("close", "far"):
        lead += f" {ref_text(anchors[0])}"
    return as_question(b, f"{lead}, {ref_text(r1)} or {ref_text(r2)}?")


def _which_anchored(s: Slots, rel: str):
    got = s.ref(0)
    if got is None:
        return None
    return _which(s, rel, anchors=(got[0],))


register("closer", COMPARISON, _which_anchored, "close", hops=1)
register("farther", COMPARISON, _which_anchored, "far", hops=1)
register("which_larger", COMPARISON, _which, "large")
register("which_smaller", COMPARISON, _which, "small")


def _is_bigger(s: Slots, larger: bool):
    pair = two_refs(s, size_ratio=SIZE_PAIR_RATIO)
    if pair is None:
        return None
    (r1, _), (r2, _) = pair
    b = ProgramBuilder()
    x, y = ref_node(b, r1), ref_node(b, r2)
    (b.larger if larger else b.smaller)(x, y)
    word = "larger" if larger else "smaller"
    return as_question(b, f"Is {ref_text(r1)} {word} than {ref_text(r2)}?")


register("is_larger", COMPARISON, _is_bigger, True)
register("is_smaller", COMPARISON, _is_bigger, False)


def _more_side(s: Slots, side: str):
    got = view_prefix(s)
    if got is None:
        return None
    vp, prefix = got
    return _which(s, side, prefix, anchors=vp)


register("more_left", COMPARISON, _more_side, "left", hops=1)
register("more_right", COMPARISON, _more_side, "right", hops=1)
