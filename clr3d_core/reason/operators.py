"""The operator registry: the paper's program operators, their types and what each computes.

Value types flowing between steps:

* ``objects``: a set of instances, a sorted tuple of instance ids;
* ``object``: one instance id;
* ``rooms``: a set of rooms, a sorted tuple of room ids;
* ``number`` (int), ``bool``, ``concept`` (a word).

Each operator is registered with :func:`register_operator` as an :class:`Operator`: its argument
kinds, a typing rule (``signature(args) -> allowed input type tuples``), its output type and its
implementation ``fn(ctx, inputs, args) -> Output``. Relation operators take ``k`` anchor objects
after their candidates, ``k`` being the relation's number of anchors
(:data:`~clr3d_core.reason.relations.RELATIONS`). ``ctx`` is the executor's
:class:`~clr3d_core.reason.executor.ExecutionContext`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from .relations import COMPARATIVES, RELATIONS
from .sceneview import normalize_concept

ARG_KINDS = {
    "concept": "a concept word (open vocabulary)",
    "relation": f"a relation: {', '.join(RELATIONS)}",
    "comparative": f"a relation with comparative forms: {', '.join(COMPARATIVES)}",
    "attribute": "what to query: category or room_type",
    "room_mode": "has (rooms with an instance of the concept), lacks (rooms without one) or "
                 "type (rooms of that type; the type 'room' is every room)",
}
ATTRIBUTES = ("category", "room_type")
ANY_ROOM = "room"
"""FILTER_ROOM[room,type]: every room ("how many rooms are there?"), whatever its type."""
ROOM_MODES = ("has", "lacks", "type")


@dataclass(frozen=True)
class Output:
    """A step's value plus, optionally, the instance and room ids it is about (to highlight).

    presumed : for an empty set of objects that a definite description may be made of ("the
        cup" when FILTER found no cup), a function returning the one instance the description
        is then taken to mean (:meth:`~clr3d_core.reason.executor.ExecutionContext.presume`):
        FILTER's most concept-like candidate, RELATION's best-scoring one. None otherwise.
    concept : the concept FILTER matched its objects by, which a definite description among
        several of them may choose by (the executor's ``definite="likeliest"``). None otherwise.
    """

    value: Any
    objects: tuple[int, ...] | None = None
    rooms: tuple[int, ...] | None = None
    presumed: Callable[[], int] | None = None
    concept: str | None = None


@dataclass(frozen=True)
class Operator:
    """One operator: ``signature(args)`` lists the allowed input type tuples."""

    name: str
    arg_kinds: tuple[str, ...]
    signature: Callable[[tuple[str, ...]], list[tuple[str, ...]]]
    output: str
    fn: Callable[[Any, tuple, tuple[str, ...]], Output]
    doc: str


OPERATORS: dict[str, Operator] = {}


def register_operator(op: Operator) -> None:
    """Add (or replace) an operator in the registry."""
    OPERATORS[op.name] = op


def _check_args(op: Operator, args: tuple[str, ...]) -> None:
    if len(args) != len(op.arg_kinds):
        kinds = ", ".join(op.arg_kinds) or "none"
        raise InputError(f"takes {len(op.arg_kinds)} argument(s) ({kinds}), got {list(args)}")
    for kind, a in zip(op.arg_kinds, args):
        ok = {"concept": bool(normalize_concept(a)), "relation": a in RELATIONS,
              "comparative": a in COMPARATIVES, "attribute": a in ATTRIBUTES,
              "room_mode": a in ROOM_MODES}[kind]
        if not ok:
            raise InputError(f"argument {a!r} is not {ARG_KINDS[kind]}")


def output_type(name: str, args: tuple[str, ...], input_types: tuple[str, ...]) -> str:
    """Type-check one step; return its output type or raise :class:`InputError`."""
    op = OPERATORS.get(name)
    if op is None:
        raise InputError(f"unknown operator; known operators: {', '.join(OPERATORS)}")
    _check_args(op, args)
    allowed = op.signature(args)
    if tuple(input_types) not in allowed:
        want = " or ".join("(" + ", ".join(t) + ")" for t in allowed)
        raise InputError(f"inputs of type ({', '.join(input_types)}) where {want} expected")
    return op.output


def _anchors(args: tuple[str, ...]) -> tuple[str, ...]:
    return ("object",) * RELATIONS[args[0]].anchors


# --- implementations ---------------------------------------------------------------------------

def _filter(ctx, inputs, args):
    pool = inputs[0] if inputs else ctx.all_objects
    hits = tuple(i for i in pool if ctx.matches(i, args[0]))
    return Output(hits, presumed=None if hits else (lambda: ctx.most_like(args[0], pool)),
                  concept=args[0])


def _get_instance(ctx, inputs, args):
    source = ctx.input_outputs[0] if ctx.input_outputs else None
    if not inputs[0] and ctx.presume and source is not None and source.presumed is not None:
        return Output(source.presumed())
    return Output(ctx.single(inputs[0], source.concept if source is not None else None))


def _query(ctx, inputs, args):
    inst = ctx.instance(inputs[0])
    if args[0] == "category":
        return Output(ctx.category(inst.id), (inst.id,))
    room = ctx.room(inst.room)
    return Output(room.type, (inst.id,), (room.id,))


def _about(ctx, ids: tuple[int, ...]) -> tuple[int, ...]:
    """What the set ``ids`` (the value of the step's input) is about, to highlight: the input's
    own objects when it has them (a relation's matches with its anchors), else ``ids``."""
    source = ctx.input_outputs[0] if ctx.input_outputs else None
    return source.objects if source is not None and source.objects is not None else ids


def _count(ctx, inputs, args):
    return Output(len(inputs[0]), _about(ctx, inputs[0]))


def _exist(ctx, inputs, args):
    return Output(len(inputs[0]) > 0, _about(ctx, inputs[0]))


def _room_instances(ctx, inputs, args):
    rooms = set(inputs[0])
    return Output(tuple(i for i in ctx.all_objects if ctx.instance(i).room in rooms))


def _filter_room(ctx, inputs, args):
    concept, mode = args
    pool = inputs[0] if inputs else ctx.all_rooms
    if mode == "type":
        if normalize_concept(concept) == ANY_ROOM:
            return Output(tuple(pool))
        return Output(tuple(r for r in pool if ctx.room_matches(r, concept)))
    having = {ctx.instance(i).room for i in ctx.all_objects if ctx.matches(i, concept)}
    return Output(tuple(r for r in pool if (r in having) == (mode == "has")))


def _count_room(ctx, inputs, args):
    return Output(len(inputs[0]), rooms=inputs[0])


def _exist_room(ctx, inputs, args):
    return Output(len(inputs[0]) > 0, rooms=inputs[0])


def _related_output(ctx, relation: str, pool: tuple[int, ...], anchors: tuple[int, ...],
                    concept: str | None = None):
    hits = ctx.related(relation, pool, anchors)
    return Output(hits, hits + tuple(anchors), presumed=None if hits else
                  (lambda: ctx.nearest_related(relation, pool, anchors, concept)))


def _relation(ctx, inputs, args):
    return _related_output(ctx, args[0], ctx.all_objects, inputs)


def _filter_relation(ctx, inputs, args):
    source = ctx.input_outputs[0] if ctx.input_outputs else None
    return _related_output(ctx, args[0], inputs[0], inputs[1:],
                           source.concept if source is not None else None)


def _exist_relation(ctx, inputs, args):
    hits = ctx.related(args[0], inputs[0], inputs[1:])
    return Output(bool(hits), (hits or inputs[0]) + tuple(inputs[1:]))


def _count_relation(ctx, inputs, args):
    hits = ctx.related(args[0], inputs[0], inputs[1:])
    return Output(len(hits), hits + tuple(inputs[1:]))


def _relation_more(ctx, inputs, args):
    a, b, anchors = inputs[0], inputs[1], inputs[2:]
    if a == b:
        raise ctx.error(f"RELATION_MORE[{args[0]}] compares an object with itself")
    return Output(ctx.most(args[0], (a, b), anchors), (a, b, *anchors))


def _relation_most(ctx, inputs, args):
    k = RELATIONS[args[0]].anchors
    anchors = inputs[len(inputs) - k:]
    pool = inputs[0] if len(inputs) > k else ctx.all_objects
    return Output(ctx.most(args[0], pool, anchors, superlative=True))


def _compare(sign: int):
    def fn(ctx, inputs, args):
        a, b = inputs
        if ctx.input_types == ("object", "object"):
            da = ctx.size(a) - ctx.size(b)
            ctx.note_margin(abs(da))
            return Output(sign * da > 0, (a, b))
        return Output(sign * (a - b) > 0)
    return fn


def _equal(ctx, inputs, args):
    return Output(inputs[0] == inputs[1])


def _same(types: tuple[str, ...]):
    return lambda args: [types]


for _op in (
    Operator("FILTER", ("concept",), lambda a: [(), ("objects",)], "objects", _filter,
             "The instances (of the input set, or of the scene) matching the concept."),
    Operator("GET_INSTANCE", (), _same(("objects",)), "object", _get_instance,
             "The one instance of a set; an execution error unless it has exactly one (see "
             "the executor's 'definite' and 'presume' for perceived scenes)."),
    Operator("QUERY", ("attribute",), _same(("object",)), "concept", _query,
             "An instance's category (its label) or the type of the room it is in."),
    Operator("COUNT", (), _same(("objects",)), "number", _count, "The size of a set."),
    Operator("EXIST", (), _same(("objects",)), "bool", _exist, "Whether a set is not empty."),
    Operator("GET_ROOM_INSTANCE", (), _same(("rooms",)), "objects", _room_instances,
             "The instances in any of the rooms."),
    Operator("FILTER_ROOM", ("concept", "room_mode"), lambda a: [(), ("rooms",)], "rooms",
             _filter_room,
             "The rooms (of the input, or all) that have / lack an instance of the concept, or "
             "are of that type."),
    Operator("COUNT_ROOM", (), _same(("rooms",)), "number", _count_room,
             "The number of rooms in a set."),
    Operator("EXIST_ROOM", (), _same(("rooms",)), "bool", _exist_room,
             "Whether a set of rooms is not empty."),
    Operator("RELATION", ("relation",), lambda a: [_anchors(a)], "objects", _relation,
             "Every instance of the scene in the relation to the anchor(s) (or, with no "
             "anchors, having the property)."),
    Operator("FILTER_RELATION", ("relation",), lambda a: [("objects",) + _anchors(a)],
             "objects", _filter_relation,
             "The instances of the input set in the relation to the anchor(s)."),
    Operator("EXIST_RELATION", ("relation",), lambda a: [("objects",) + _anchors(a)], "bool",
             _exist_relation,
             "Whether an instance of the input set is in the relation to the anchor(s)."),
    Operator("COUNT_RELATION", ("relation",), lambda a: [("objects",) + _anchors(a)],
             "number", _count_relation,
             "How many instances of the input set are in the relation to the anchor(s)."),
    Operator("RELATION_MORE", ("comparative",),
             lambda a: [("object", "object") + _anchors(a)], "object", _relation_more,
             "Of two instances, the one for which the relation holds more (closer, larger, "
             "more to the left...)."),
    Operator("RELATION_MOST", ("comparative",),
             lambda a: [_anchors(a), ("objects",) + _anchors(a)], "object", _relation_most,
             "Of the input set (or the scene), the instance for which the relation holds most "
             "(closest, largest, leftmost...); anchors are never candidates, and for left/right "
             "only instances in front of the viewer are."),
    Operator("LARGER_THAN", (), lambda a: [("number", "number"), ("object", "object")], "bool",
             _compare(+1), "Whether the first number is greater, or the first instance larger "
             "(by box size), than the second."),
    Operator("SMALLER_THAN", (), lambda a: [("number", "number"), ("object", "object")], "bool",
             _compare(-1), "Whether the first number is smaller, or the first instance smaller "
             "(by box size), than the second."),
    Operator("EQUAL", (), lambda a: [("number", "number"), ("object", "object")], "bool",
             _equal, "Whether two numbers are equal, or two steps give the same instance (not "
             "one of the paper's operators): 'are there as many chairs as tables', and 'is the "
             "tv closer to the sofa than the lamp' as EQUAL(RELATION_MORE[close](tv, lamp, "
             "sofa), tv)."),
):
    register_operator(_op)
