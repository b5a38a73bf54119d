"""Question templates over a scene view: text and program, built from sampled slots.

Each template is a function ``fn(slots) -> (text, Program) | None`` registered with
:func:`template` under an id, a family (0 concept, 1 counting, 2 relation, 3 comparison), the
number of relation hops, and the least number of rooms a scene needs for it; a body that several
templates share (:mod:`clr3d_core.datagen.templates_shapes`) is registered once per id with its
arguments by :func:`register`. ``slots`` is a
:class:`Slots` that samples concept words, room types and *referring expressions* (a unique
description of one object, "the cup on top of the table close to the sofa") from the scene.

Templates only propose questions; :func:`~clr3d_core.datagen.questions.generate_questions`
answers them with the executor under a decision margin and rejects those that are ambiguous.
Programs are composed with :class:`~clr3d_core.reason.builder.ProgramBuilder`, the same builder
the grammar parser uses, so a question and its parse agree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..reason.builder import ProgramBuilder
from ..reason.executor import ExecutionError, execute
from ..reason.program import Program
from ..reason.relations import RELATIONS, GeometricRelations, box_size
from ..reason.sceneview import Instance, SceneView

FAMILIES = ("concept", "counting", "relation", "comparison")
"""Family names by index, as in 3DMV-VQA."""

ANCHORED = ("on_top_of", "inside", "above", "below", "close", "far")
"""Relations with one anchor that relational descriptions and questions use."""

OPPOSITE_SIDE = {"left": "right", "right": "left"}
"""The side whose subjects are the foils of a left/right question (see ``Slots.foil_label``)."""

Ref = tuple
"""A referring expression: ``("the", label)`` or ``("rel", label, relation, anchor_ref)``."""


@dataclass(frozen=True)
class Template:
    id: str
    family: int
    hops: int
    min_rooms: int
    fn: Callable[["Slots"], "tuple[str, Program] | None"]


TEMPLATES: dict[str, Template] = {}


def template(id: str, family: int, hops: int = 0, min_rooms: int = 1):
    """Register a template function under ``id``."""
    def deco(fn):
        TEMPLATES[id] = Template(id, family, hops, min_rooms, fn)
        return fn
    return deco


def register(id: str, family: int, fn: Callable[..., "tuple[str, Program] | None"], *args,
             hops: int = 0, min_rooms: int = 1) -> None:
    """Register ``fn(slots, *args)`` under ``id``: one shared body serves several templates.

    Templates are tried in the order they are registered, drawing from one random generator, so
    the order of the ``register`` and ``template`` calls is part of every generated dataset.
    """
    def body(slots: "Slots"):
        return fn(slots, *args)
    body.__qualname__ = body.__name__ = f"{fn.__name__}[{id}]"
    TEMPLATES[id] = Template(id, family, hops, min_rooms, body)


def ref_text(ref: Ref) -> str:
    """English for a referring expression (relations nest to the right)."""
    if ref[0] == "the":
        return f"the {ref[1]}"
    return f"the {ref[1]} {RELATIONS[ref[2]].phrase} {ref_text(ref[3])}"


def ref_node(b: ProgramBuilder, ref: Ref) -> int:
    """The builder node (one object) a referring expression denotes."""
    if ref[0] == "the":
        return b.unique(b.filter(ref[1]))
    return b.unique(b.relate(ref[2], (ref_node(b, ref[3]),), within=b.filter(ref[1])))


class Slots:
    """Samples slot values from one scene view with one random generator."""

    def __init__(self, view: SceneView, rng: np.random.Generator, vocabulary: tuple[str, ...],
                 margins: dict[str, float]) -> None:
        self.view, self.rng, self.margins = view, rng, margins
        self.objects: list[Instance] = list(view.instances())
        self.by_label: dict[str, list[Instance]] = {}
        for o in self.objects:
            self.by_label.setdefault(o.label, []).append(o)
        self.labels = sorted(self.by_label)
        self.unique_labels = [l for l in self.labels if len(self.by_label[l]) == 1]
        types = [r.type for r in view.rooms()]
        self.room_types = sorted(t for t in set(types) if types.count(t) == 1)
        self.vocabulary = sorted(set(vocabulary) | set(self.labels))
        self.geo = GeometricRelations()
        self._room_of = {o.id: o.room for o in self.objects}
        self._holders: dict[str, frozenset[str]] = {}

    def need(self, relation: str) -> float:
        """The decision margin required for ``relation``."""
        return self.margins.get(relation, self.margins["default"])

    def pick(self, seq):
        """A random element of a non-empty sequence, or None."""
        seq = list(seq)
        return seq[int(self.rng.integers(len(seq)))] if seq else None

    def label(self) -> str | None:
        """A label present in the scene."""
        return self.pick(self.labels)

    def any_label(self) -> str | None:
        """Half the time a present label, otherwise any vocabulary word (maybe absent)."""
        return self.label() if self.rng.random() < 0.5 else self.pick(self.vocabulary)

    def unique_label(self, exclude: tuple[str, ...] = ()) -> str | None:
        return self.pick([l for l in self.unique_labels if l not in exclude])

    def single_room_label(self) -> str | None:
        """A unique label (so "the room with the X" names one room)."""
        return self.unique_label()

    def viewpoint(self) -> tuple[Ref, Ref] | None:
        """(target, viewer) refs of two unique objects of one room, at least 1 m apart."""
        t = self.unique_label()
        if t is None:
            return None
        a = self.by_label[t][0]
        v = self.pick([l for l in self.unique_labels
                       if l != t and self.by_label[l][0].room == a.room])
        if v is None:
            return None
        b = self.by_label[v][0]
        if np.linalg.norm(a.center[:2] - b.center[:2]) < 1.0:
            return None
        return ("the", t), ("the", v)

    def ref(self, hops: int = 0, exclude: tuple[int, ...] = (),
            keep: Callable[[Instance], bool] | None = None) -> tuple[Ref, Instance] | None:
        """A description with ``hops`` relations of a random object (not in ``exclude``, and
        passing ``keep`` if given)."""
        pool = [o for o in self.objects if o.id not in exclude and (keep is None or keep(o))]
        if hops == 0:
            pool = [o for o in pool if len(self.by_label[o.label]) == 1]
        obj = self.pick(pool)
        if obj is None:
            return None
        r = self.describe(obj, hops, avoid=(obj.id,))
        return None if r is None else (r, obj)

    def describe(self, obj: Instance, hops: int, avoid: tuple[int, ...] = ()) -> Ref | None:
        """A description of ``obj`` with exactly ``hops`` relations, unique and unambiguous."""
        if hops == 0:
            return ("the", obj.label) if len(self.by_label[obj.label]) == 1 else None
        for rel in self.rng.permutation(ANCHORED):
            rel = str(rel)
            anchors = [a for a in self.objects if a.id not in avoid
                       and self.geo.score(rel, obj, (a,)) > self.need(rel)]
            for k in self.rng.permutation(len(anchors))[:3]:
                a = anchors[int(k)]
                sub = self.describe(a, hops - 1, avoid + (a.id,))
                if sub is None:
                    continue
                ref = ("rel", obj.label, rel, sub)
                if self.denotes(ref) == obj.id:
                    return ref
        return None

    def denotes(self, ref: Ref) -> int | None:
        """The object id a description picks out unambiguously, or None."""
        b = ProgramBuilder()
        b.query(ref_node(b, ref))
        try:
            res = execute(b.build(), self.view, require_margin=self.margins)
        except ExecutionError:
            return None
        return res.highlight[0] if len(res.highlight) == 1 else None

    def related_label(self, rel: str, anchors: tuple[Instance, ...]) -> str | None:
        """The label of a random object for which ``rel`` to ``anchors`` holds."""
        ids = {a.id for a in anchors}
        return self.pick(sorted({o.label for o in self.objects if o.id not in ids
                                 and self.geo.score(rel, o, anchors) > self.need(rel)}))

    def subject_label(self, rel: str, anchors: tuple[Instance, ...],
                      p_related: float) -> str | None:
        """The subject of "Is there a cup on top of the table?" (and of its counting twin).

        With probability ``p_related`` a label for which ``rel`` to ``anchors`` holds (the
        answer leans to "yes"), otherwise a foil (:meth:`foil_label`, the answer leans to "no").
        None when ``rel`` holds for no object and ``anchors``: asked about such anchors, every
        question would be "no" / "0", and the anchor's words alone would give that away.
        """
        related = self.related_label(rel, anchors)
        if related is None:
            return None
        if self.rng.random() < p_related:
            return related
        return self.foil_label(rel, anchors)

    def foil_label(self, rel: str, anchors: tuple[Instance, ...]) -> str | None:
        """A present label for which ``rel`` to ``anchors`` does not hold, drawn from the same
        kind of objects as the labels for which it does, so that a question's words do not tell
        a "no" from a "yes" (bias control): a label that is ``rel`` to *another* object of the
        scene ("Is there a cup on top of the bed?" where a cup stands on the desk), for left /
        right one on the other side; any other present label when there is none.
        """
        ids = {a.id for a in anchors}
        holding = {o.label for o in self.objects if o.id not in ids
                   and self.geo.score(rel, o, anchors) > -self.need(rel)}
        if rel in OPPOSITE_SIDE:
            pool = {o.label for o in self.objects if o.id not in ids
                    and self.geo.score(OPPOSITE_SIDE[rel], o, anchors) > self.need(rel)}
        elif len(anchors) == 1:
            pool = self.holders(rel)
        else:
            pool = set()
        foils = sorted(set(pool) - holding) or sorted(set(self.labels) - holding)
        return self.pick(foils)

    def holders(self, rel: str) -> frozenset[str]:
        """Labels of the objects for which the one-anchor relation ``rel`` holds to some other
        object of the scene (cached per relation)."""
        if rel not in self._holders:
            self._holders[rel] = frozenset(
                o.label for o in self.objects
                if any(a.id != o.id and self.geo.score(rel, o, (a,)) > self.need(rel)
                       for a in self.objects))
        return self._holders[rel]

    def similar_size(self, obj: Instance, ratio: float) -> Callable[[Instance], bool]:
        """A ``keep`` predicate for :meth:`ref`: objects whose size (cube root of the box
        volume) is within ``ratio`` of ``obj``'s, so that "Which is larger, the sofa or the
        cup?" (answered by the words alone) is not asked."""
        size = max(box_size(obj), 1e-6)
        return lambda o: 1.0 / ratio <= max(box_size(o), 1e-6) / size <= ratio

    def instance(self, ref: Ref) -> Instance:
        """The object of a 0-hop ref."""
        return self.by_label[ref[1]][0]


def as_question(b: ProgramBuilder, text: str) -> tuple[str, Program]:
    """A template's proposal: its text and the program built so far."""
    return text, b.build()


def room_with(b: ProgramBuilder, label: str, mode: str = "has") -> int:
    """The objects of the rooms that have (or lack) an instance of ``label``."""
    return b.room_objects(b.rooms(label, mode))


def room_of_type(b: ProgramBuilder, room_type: str) -> int:
    """The objects of the rooms of ``room_type``."""
    return b.room_objects(b.rooms(room_type, "type"))
