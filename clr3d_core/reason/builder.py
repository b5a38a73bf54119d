"""Build programs from parts, in one canonical shape shared by the generator and the parser.

Both the question generator (:mod:`clr3d_core.datagen.templates`) and the grammar parser
(:mod:`clr3d_core.reason.grammar`) compose programs with :class:`ProgramBuilder`, so a question
and its parse give the same program. Canonical choices made here:

* a relation over a concept's instances is ``FILTER_RELATION(FILTER[c], anchors)``; over every
  instance ("what is on the table") it is ``RELATION(anchors)``;
* ``exist`` / ``count`` of a ``FILTER_RELATION`` fold into ``EXIST_RELATION`` /
  ``COUNT_RELATION`` with the same inputs.

Nodes are step indices (ints); :meth:`ProgramBuilder.build` keeps only the steps the answer
needs, in order.
"""

from __future__ import annotations

from .program import Program, Step
from .sceneview import normalize_concept


class ProgramBuilder:
    """Accumulates steps; each method returns the new node (step index)."""

    def __init__(self) -> None:
        self.steps: list[Step] = []

    def _add(self, op: str, inputs: tuple[int, ...] = (), args: tuple[str, ...] = ()) -> int:
        self.steps.append(Step(op, tuple(inputs), tuple(args)))
        return len(self.steps) - 1

    # objects
    def filter(self, concept: str, within: int | None = None) -> int:
        return self._add("FILTER", () if within is None else (within,),
                         (normalize_concept(concept),))

    def unique(self, objects: int) -> int:
        return self._add("GET_INSTANCE", (objects,))

    def relate(self, relation: str, anchors: tuple[int, ...] = (),
               within: int | None = None) -> int:
        if within is None:
            return self._add("RELATION", anchors, (relation,))
        return self._add("FILTER_RELATION", (within, *anchors), (relation,))

    def room_objects(self, rooms: int) -> int:
        return self._add("GET_ROOM_INSTANCE", (rooms,))

    # rooms
    def rooms(self, concept: str, mode: str = "has", within: int | None = None) -> int:
        return self._add("FILTER_ROOM", () if within is None else (within,),
                         (normalize_concept(concept), mode))

    # answers
    def _fold(self, objects: int, plain: str, folded: str) -> int:
        s = self.steps[objects]
        if s.op == "FILTER_RELATION":
            return self._add(folded, s.inputs, s.args)
        return self._add(plain, (objects,))

    def exist(self, objects: int) -> int:
        return self._fold(objects, "EXIST", "EXIST_RELATION")

    def count(self, objects: int) -> int:
        return self._fold(objects, "COUNT", "COUNT_RELATION")

    def exist_rooms(self, rooms: int) -> int:
        return self._add("EXIST_ROOM", (rooms,))

    def count_rooms(self, rooms: int) -> int:
        return self._add("COUNT_ROOM", (rooms,))

    def query(self, obj: int, attribute: str = "category") -> int:
        return self._add("QUERY", (obj,), (attribute,))

    def more(self, relation: str, a: int, b: int, anchors: tuple[int, ...] = ()) -> int:
        return self._add("RELATION_MORE", (a, b, *anchors), (relation,))

    def most(self, relation: str, anchors: tuple[int, ...] = (),
             within: int | None = None) -> int:
        return self._add("RELATION_MOST", anchors if within is None else (within, *anchors),
                         (relation,))

    def larger(self, a: int, b: int) -> int:
        return self._add("LARGER_THAN", (a, b))

    def smaller(self, a: int, b: int) -> int:
        return self._add("SMALLER_THAN", (a, b))

    def equal(self, a: int, b: int) -> int:
        return self._add("EQUAL", (a, b))

    def build(self, answer: int | None = None) -> Program:
        """The program computing node ``answer`` (default: the last one), unused steps dropped."""
        root = len(self.steps) - 1 if answer is None else answer
        keep: set[int] = set()
        stack = [root]
        while stack:
            i = stack.pop()
            if i not in keep:
                keep.add(i)
                stack.extend(self.steps[i].inputs)
        order = sorted(keep)
        remap = {old: new for new, old in enumerate(order)}
        return Program(tuple(Step(self.steps[i].op, tuple(remap[j] for j in self.steps[i].inputs),
                                  self.steps[i].args) for i in order))
