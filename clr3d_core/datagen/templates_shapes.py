"""Template bodies shared by several templates; see :mod:`clr3d_core.datagen.templates`.

Many templates differ only in the answer operator or in one relation word: "Is there a cup on
the left?" and "How many cups are on the left?" sample the same slots and build the same
relation, then end in EXIST or COUNT. Each function here is one such shape, parameterised by the
answer operator ``op``:

* ``"exist"`` asks "Is there a cup ...?" and ends in EXIST;
* ``"count"`` asks "How many cups are ...?" (or "How many objects are ...?") and ends in COUNT;
* ``"what"`` asks "What is ...?" and ends in QUERY of the one object.

:mod:`~clr3d_core.datagen.templates_concepts` and
:mod:`~clr3d_core.datagen.templates_relations` register them under their ids with
:func:`~clr3d_core.datagen.templates.register`. Every function returns ``(text, Program)``, or
None when the scene has no fitting slots. Slots are drawn from the one random generator in a
fixed order; changing that order changes every generated dataset.
"""

from __future__ import annotations

from collections.abc import Callable

from ..reason.builder import ProgramBuilder
from ..reason.lexicon import article, pluralize
from ..reason.program import Program
from ..reason.relations import RELATIONS
from ..reason.sceneview import Instance
from .templates import Ref, Slots, as_question, ref_node, ref_text, room_of_type, room_with

Proposal = "tuple[str, Program] | None"
"""What a template returns: its text and program, or None when the scene has no fitting slots."""

ANSWERS: dict[str, Callable[[ProgramBuilder, int], int]] = {
    "exist": ProgramBuilder.exist,
    "count": ProgramBuilder.count,
    "what": lambda b, objects: b.query(b.unique(objects)),
}
"""Answer operator name -> how it ends a program over a node of objects."""


def ask_text(op: str, label: str | None, tail: str = "", prefix: str = "") -> str:
    """The question ``op`` asks about ``label`` (None: any object), ending in ``tail``.

    ``prefix`` (a viewpoint clause such as "Viewing the bed from the door, ") starts the
    sentence; the question then continues in lower case.
    """
    if op == "exist":
        lead = f"Is there {article(label)}"
    elif op == "count":
        lead = f"How many {'objects' if label is None else pluralize(label)} are"
    else:
        lead = "What is"
    if prefix:
        lead = prefix + lead[0].lower() + lead[1:]
    return f"{lead} {tail}?" if tail else f"{lead}?"


def label_question(op: str, label: str, text: str,
                   scope: Callable[[ProgramBuilder], int] | None = None) -> Proposal:
    """``op`` over the objects labelled ``label``, among the objects ``scope(b)`` adds if given."""
    b = ProgramBuilder()
    ANSWERS[op](b, b.filter(label, within=None if scope is None else scope(b)))
    return as_question(b, text)


def related_question(op: str, rel: str, anchors: tuple[Ref, ...], label: str | None,
                     text: str) -> Proposal:
    """``op`` over the objects (labelled ``label``, if given) in relation ``rel`` to the objects
    the referring expressions ``anchors`` denote (none for unary relations such as large)."""
    b = ProgramBuilder()
    nodes = tuple(ref_node(b, r) for r in anchors)
    ANSWERS[op](b, b.relate(rel, nodes, within=None if label is None else b.filter(label)))
    return as_question(b, text)


def most_question(rel: str, anchors: tuple[Ref, ...], text: str,
                  scope: Callable[[ProgramBuilder], int] | None = None) -> Proposal:
    """The object most ``rel`` (to ``anchors``), among the objects ``scope(b)`` adds if given."""
    b = ProgramBuilder()
    nodes = tuple(ref_node(b, r) for r in anchors)
    b.query(b.most(rel, nodes, within=None if scope is None else scope(b)))
    return as_question(b, text)


def other_room_label(s: Slots, label: str | None) -> str | None:
    """A unique label other than ``label``, naming one room ("the room with the bed")."""
    c = s.single_room_label()
    return None if c is None or label == c else c


def in_room_type(s: Slots, op: str, pick_label: Callable[[Slots], str | None]) -> Proposal:
    """``op`` over a label's objects in a room type: "How many chairs are in the kitchen?"."""
    label, r = pick_label(s), s.pick(s.room_types)
    if r is None:
        return None
    return label_question(op, label, ask_text(op, label, f"in the {r}"),
                          lambda b: room_of_type(b, r))


def in_room_with(s: Slots, op: str, pick_label: Callable[[Slots], str | None],
                 room_first: bool = False) -> Proposal:
    """``op`` over a label's objects in the room with another object: "Is there a lamp in the
    room with the bed?" (``room_first``: "Does the room with the bed have a lamp?")."""
    label = pick_label(s)
    c = other_room_label(s, label)
    if c is None:
        return None
    text = (f"Does the room with the {c} have {article(label)}?" if room_first
            else ask_text(op, label, f"in the room with the {c}"))
    return label_question(op, label, text, lambda b: room_with(b, c))


def related_to_ref(s: Slots, op: str, rel: str, hops: int, p_related: float | None = None,
                   definite: bool = False) -> Proposal:
    """``op`` over the objects in relation ``rel`` to an object described with ``hops`` hops.

    ``p_related`` None asks about any object ("What is on top of the table?"); otherwise about a
    label drawn with :meth:`~clr3d_core.datagen.templates.Slots.subject_label`. ``definite``
    asks about the one object of a unique label ("Is the cup on top of the table?").
    """
    got = s.ref(hops)
    if got is None:
        return None
    ref, anchor = got
    label = None
    if p_related is not None:
        label = s.subject_label(rel, (anchor,), p_related)
        if label is None or (definite and label not in s.unique_labels):
            return None
    tail = f"{RELATIONS[rel].phrase} {ref_text(ref)}"
    text = f"Is the {label} {tail}?" if definite else ask_text(op, label, tail)
    return related_question(op, rel, (ref,), label, text)


SIZE_PAIR_RATIO = 2.0
"""Most ratio of the sizes of the two objects a size comparison names ("Is the chair larger
than the table?"): pairs of very different sizes are answered by the words alone."""


def two_refs(s: Slots, exclude: tuple[int, ...] = (), size_ratio: float | None = None
             ) -> tuple[tuple[Ref, Instance], tuple[Ref, Instance]] | None:
    """Two 0-hop descriptions (with their objects) of objects of different labels, neither in
    ``exclude``; with ``size_ratio``, of sizes within that ratio of each other."""
    first = s.ref(0, exclude)
    if first is None:
        return None
    keep = None if size_ratio is None else s.similar_size(first[1], size_ratio)
    second = s.ref(0, exclude + (first[1].id,), keep)
    if second is None or second[1].label == first[1].label:
        return None
    return first, second


def between(s: Slots, op: str, p_related: float | None = None) -> Proposal:
    """``op`` over the objects between two others ("How many objects are between the bed and the
    door?"); ``p_related`` as in :func:`related_to_ref`."""
    pair = two_refs(s)
    if pair is None:
        return None
    (r1, o1), (r2, o2) = pair
    label = None
    if p_related is not None:
        label = s.subject_label("between", (o1, o2), p_related)
        if label is None:
            return None
    text = ask_text(op, label, f"between {ref_text(r1)} and {ref_text(r2)}")
    return related_question(op, "between", (r1, r2), label, text)


def view_prefix(s: Slots) -> tuple[tuple[Ref, Ref], str] | None:
    """A viewpoint (target, viewer refs) and its clause "Viewing the X from the Y, "."""
    vp = s.viewpoint()
    if vp is None:
        return None
    return vp, f"Viewing {ref_text(vp[0])} from {ref_text(vp[1])}, "


def on_side(s: Slots, op: str, side: str, p_related: float) -> Proposal:
    """``op`` over a label's objects on the left or right under a viewpoint: "Viewing the bed
    from the door, how many chairs are on the left?"."""
    got = view_prefix(s)
    if got is None:
        return None
    (t, v), prefix = got
    label = s.subject_label(side, (s.instance(t), s.instance(v)), p_related)
    if label is None:
        return None
    return related_question(op, side, (t, v), label,
                            ask_text(op, label, f"on the {side}", prefix))
