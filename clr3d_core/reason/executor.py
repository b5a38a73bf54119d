"""Run a program on a scene view: the answer, a trace of every step, what to highlight.

:func:`execute` type-checks the program, then evaluates its steps in order with the operators of
:mod:`clr3d_core.reason.operators` on a :class:`~clr3d_core.reason.sceneview.SceneView`, using a
relation back-end chosen by name (:mod:`clr3d_core.reason.relations`).

**Highlight.** The instances (and rooms) the answer is about, from the last step back: a
queried or chosen object (QUERY, a superlative, a comparative's winner); a counted or tested
set (COUNT, EXIST); for a relation (RELATION, FILTER_RELATION, COUNT_RELATION, EXIST_RELATION)
its matches together with its anchors, so that "how many objects are on top of the dresser? 0"
shows the dresser, whichever of COUNT(RELATION) or COUNT_RELATION the parser wrote; and for an
EXIST_RELATION that finds no match, the candidates it tested with the anchors ("is the picture
above the table? no" shows the picture and the table). Comparisons of two numbers or sizes
highlight what both sides are about.

**Ambiguity control.** With ``require_margin=m`` (metres) and a metric back-end (geometric),
every relation decision, comparative and superlative must be clear by at least ``m``: a relation
score within ``m`` of its threshold, or a winner whose measure beats the runner-up by less than
``m``, raises :class:`AmbiguousError`. ``m`` may be a mapping from relation name to margin with
a ``"default"`` entry (contact relations such as on_top_of live on a centimetre scale, distances
on a decimetre one). The question generator uses this so that it only asks questions whose
answers are unambiguous under the definitions.

**Definite descriptions.** GET_INSTANCE ("the dresser") needs one object. ``definite="strict"``
(the default; the generator relies on it to reject ambiguous descriptions) raises
:class:`ExecutionError` when several match; ``definite="largest"`` takes the largest match (box
volume; ties go to the lower id), for perceived scenes where a stray fragment of another label
must not make every question about the one real dresser unanswerable; ``definite="likeliest"``
takes, among the matches of FILTER(concept), the one the view finds the most concept-like
(``view.likeness``, as presupposition below; ties and views without it: the largest), so that a
small object found by geometry alone and labelled on weak evidence (a cup on a nightstand that
is its clock) does not become "the cup" over a cup its voxels call one. Other sets (the matches
of a relation) fall back to the largest. No match is an error in all three modes.

**Superlatives about a definite object.** "What is the closest object to the clock?" never
answers another match of "the clock" (GET_INSTANCE(FILTER[clock]()), over the whole scene): the
description says there is one clock, so on a perceived scene a second instance labelled clock is
a piece of it or a misreading. The rule holds whenever another candidate is left; on a
ground-truth scene graph such a description has one match and nothing changes (the executor on
ground truth still gives every stored answer of the five benchmark datasets' 3,753 questions).
On the decision datasets it turned 2 wrong answers right and none wrong (t_sr 526 -> 526 of
615, dec_single 541 -> 543 of 691, dec_multi 604 -> 604 of 825; the nineteenth session).

**Presupposition** (``presume=True``, for perceived scenes). A definite description presupposes
that its object exists: "the cup" in "what is left of the cup?" asserts there is a cup. When a
perceived scene has none (its voxels were grounded to another label, or merged into a
neighbour's instance), GET_INSTANCE then takes the instance most likely to be it instead of
giving up: for FILTER(concept), the candidate whose voxels the view finds the most concept-like
(``view.likeness``, e.g. a prepared scene's mean concept probability over the instance's voxels);
for a relation ("the chair close to the table" when no chair is close enough), the candidate with
the highest relation score, when it misses by at most :data:`NEAR_MISS_M` (metric back-ends),
else, when the candidates were FILTER(concept)'s matches, the object in the relation that the
view finds the most concept-like ("the vase above the wardrobe" when the vase up there was read
as a clock, or was never found as a vase: among what is above the wardrobe, the most vase-like).
The presumed object is never one that another definite description of the question surely means
("which is closer to the lamp, the microwave or the monitor?" with no microwave found: not the
one object labelled "lamp" or "monitor"), unless nothing else is left; a description surely
means an object when it is the only one of its concept (with two books, "the book" may still be
a misread cup). On the decision datasets this turned 4 wrong comparison answers right and none
wrong (t_sr 526 -> 526 of 615, dec_single 540 -> 541 of 691, dec_multi 601 -> 604 of 825);
leaving out every object of another named concept instead lost 11 and gained 4. Two
refinements were measured there (nineteenth session) and not kept: weighting the likeness of a
candidate whose footprint is outside the size prior's usual range for the concept by 0.1 (a cup
read as a bowl keeps a cup's footprint) gave t_sr 526, dec_single 540, dec_multi 602 (3 fewer;
dropping such candidates outright: 525, 540, 598), and never presuming one object to be two
missing concepts gave 525, 541, 604 (1 fewer).
The presumed object answers QUERY[category] with the concept the question gave it, and its trace
step says what was presumed. Sets that are counted or tested for existence are never presumed:
"is there a cup?" still answers no. Without ``likeness`` (ground-truth scene graphs) nothing is
presumed from a concept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import Clr3dError
from .operators import OPERATORS, Output
from .program import Program
from .relations import RelationBackend, box_size, get_relation_backend, lateral_offset
from .sceneview import Instance, Room, SceneView, normalize_concept


DEFINITE_MODES = ("strict", "largest", "likeliest")
NEAR_MISS_M = 0.15
"""Presupposition of a relation ("the X close to the Y" when no X is close enough) takes the
best candidate only when it misses the relation's threshold by at most this (metres, metric
back-ends; the decimetre scale of close/far), so that a question about "what is on top of the
chair" does not name an object across the room."""


class ExecutionError(Clr3dError):
    """A program cannot be answered on this scene (e.g. "the chair" when there are three)."""


class AmbiguousError(ExecutionError):
    """A decision in the program is too close to a threshold (see ``require_margin``)."""


@dataclass(frozen=True)
class TraceStep:
    """One executed step: ``value`` is JSON-serialisable, ``summary`` is for people."""

    index: int
    op: str
    args: tuple[str, ...]
    inputs: tuple[int, ...]
    type: str
    value: Any
    summary: str

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "op": self.op, "args": list(self.args),
                "inputs": list(self.inputs), "type": self.type, "value": self.value,
                "summary": self.summary}


@dataclass(frozen=True)
class ExecutionResult:
    """answer: one word ("yes"/"no", a number, a concept); highlight: instance ids; rooms: ids.

    margin: the smallest decision margin met (metres; inf when no metric decision was made).
    presumed: (instance id, concept) for each object a definite description was presumed to
    mean because no instance of its concept was found (see the module docstring).
    """

    answer: str
    trace: tuple[TraceStep, ...]
    highlight: tuple[int, ...]
    rooms: tuple[int, ...]
    margin: float = math.inf
    presumed: tuple[tuple[int, str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"answer": self.answer, "highlight": list(self.highlight),
                "rooms": list(self.rooms), "trace": [t.to_dict() for t in self.trace],
                "presumed": [list(p) for p in self.presumed]}


class ExecutionContext:
    """What operators see: the scene view, the relation back-end, margin bookkeeping."""

    def __init__(self, view: SceneView, backend: RelationBackend,
                 require_margin: "float | Mapping[str, float] | None",
                 definite: str = "strict", presume: bool = False) -> None:
        if definite not in DEFINITE_MODES:
            raise ValueError(f"definite must be one of {DEFINITE_MODES}, not {definite!r}")
        self.view = view
        self.definite = definite
        self.presume = presume
        # instance id -> what a definite description presumed it to be (see the module doc)
        self.presumed: dict[int, str] = {}
        self.presumptions = 0  # how many times a description was presumed, for the trace
        self.backend = backend
        self.require_margin = require_margin
        self.margin = math.inf
        self._inst: dict[int, Instance] = {i.id: i for i in view.instances()}
        self._rooms: dict[int, Room] = {r.id: r for r in view.rooms()}
        self.all_objects = tuple(sorted(self._inst))
        self.all_rooms = tuple(sorted(self._rooms))
        self._match_cache: dict[tuple[int, str], bool] = {}
        self.input_types: tuple[str, ...] = ()
        self.input_outputs: tuple[Output, ...] = ()
        # the concepts of the program's definite descriptions GET_INSTANCE(FILTER[c]), normalised,
        # and of those that pick from the whole scene (FILTER[c]() without an input set)
        self.definites: frozenset[str] = frozenset()
        self.scene_definites: frozenset[str] = frozenset()

    def error(self, message: str) -> ExecutionError:
        return ExecutionError(message)

    def instance(self, i: int) -> Instance:
        return self._inst[i]

    def room(self, r: int) -> Room:
        if r not in self._rooms:
            raise ExecutionError(f"instance is in room {r}, which the scene does not have")
        return self._rooms[r]

    def matches(self, i: int, concept: str) -> bool:
        key = (i, normalize_concept(concept))
        if key not in self._match_cache:
            self._match_cache[key] = bool(self.view.matches(self._inst[i], key[1]))
        return self._match_cache[key]

    def room_matches(self, r: int, room_type: str) -> bool:
        return bool(self.view.room_matches(self._rooms[r], normalize_concept(room_type)))

    def single(self, ids: tuple[int, ...], concept: str | None = None) -> int:
        """The one instance ``ids`` stands for under the ``definite`` rule (module docstring);
        ``concept``: the FILTER concept the set matched, for "likeliest"."""
        if len(ids) > 1 and self.definite == "likeliest" and concept is not None:
            best = self.likeliest(concept, ids)
            if best is not None:
                return best
        if len(ids) > 1 and self.definite in ("largest", "likeliest"):
            return max(ids, key=lambda i: (self.size(i), -i))
        if len(ids) != 1:
            labels = sorted({self._inst[i].label for i in ids})
            what = f"{len(ids)} ({', '.join(labels)})" if ids else "none"
            raise ExecutionError(f"the question refers to one object, but the scene has {what}")
        return ids[0]

    def size(self, i: int) -> float:
        return box_size(self._inst[i])

    def category(self, i: int) -> str:
        """What QUERY[category] answers for instance ``i``: its label, or the concept a
        definite description presumed it to be."""
        return self.presumed.get(i, self._inst[i].label)

    def likeliest(self, concept: str, ids: tuple[int, ...]) -> int | None:
        """The member of ``ids`` the view finds the most like ``concept`` (the larger on a tie,
        then the lower id); None when the view cannot tell (no ``likeness``)."""
        likeness = getattr(self.view, "likeness", None)
        if likeness is None:
            return None
        word = normalize_concept(concept)
        return max(ids, key=lambda i: (float(likeness(self._inst[i], word)), self.size(i), -i))

    def most_like(self, concept: str, pool: tuple[int, ...]) -> int:
        """The member of ``pool`` the view finds the most like ``concept`` (presupposition of
        "the <concept>" when none matches), leaving out the objects that another definite
        description of the program surely means (the only one of its concept, ``definites``)
        while any other is left; an ExecutionError when the view cannot tell."""
        word = normalize_concept(concept)
        meant = set()
        for other in self.definites - {word}:
            hits = [i for i in self.all_objects if self.matches(i, other)]
            if len(hits) == 1:
                meant.add(hits[0])
        pool = tuple(i for i in pool if i not in meant) or pool
        likeness = getattr(self.view, "likeness", None)
        scored = [] if likeness is None else [
            (float(likeness(self._inst[i], word)), -i) for i in pool]
        scored = [s for s in scored if s[0] > 0.0]
        if not scored:
            raise ExecutionError(f"the question refers to one {concept}, but the scene has none")
        best = -max(scored)[1]
        self.presumed[best] = word
        self.presumptions += 1
        return best

    def nearest_related(self, relation: str, pool: tuple[int, ...],
                        anchors: tuple[int, ...], concept: str | None = None) -> int:
        """The member of ``pool`` (anchors excluded) with the highest ``relation`` score, when
        none is in the relation (presupposition of "the X <relation> the Y"); when none comes
        within :data:`NEAR_MISS_M` and ``pool`` is the matches of FILTER(``concept``), the object
        in the relation that the view finds the most like ``concept`` (module docstring)."""
        anchor_inst = tuple(self._inst[a] for a in anchors)
        scored = [(float(self.backend.score(relation, self._inst[i], anchor_inst)), -i)
                  for i in pool if i not in anchors] if self.backend.metric else []
        best = max(scored, default=(-math.inf, 0))
        if best[0] >= -NEAR_MISS_M:
            return -best[1]
        if concept is not None:
            return self.most_like(concept, self.related(relation, self.all_objects, anchors))
        raise ExecutionError(f"the question refers to one object {relation.replace('_', ' ')}"
                             f" the anchor, but none is")

    def note_margin(self, margin: float, relation: str = "default") -> None:
        """Record a decision margin (metres); enforce ``require_margin`` when set."""
        if not self.backend.metric:
            return
        self.margin = min(self.margin, margin)
        need = self.require_margin
        if isinstance(need, Mapping):
            need = need.get(relation, need.get("default"))
        if need is not None and margin < need:
            raise AmbiguousError(f"a {relation} decision is within {margin:.3f} m of its "
                                 f"threshold (required margin {need} m)")

    def related(self, relation: str, pool: tuple[int, ...],
                anchors: tuple[int, ...]) -> tuple[int, ...]:
        """Members of ``pool`` (anchors excluded) for which ``relation`` holds."""
        anchor_inst = tuple(self._inst[a] for a in anchors)
        hits = []
        for i in pool:
            if i in anchors:
                continue
            s = float(self.backend.score(relation, self._inst[i], anchor_inst))
            self.note_margin(abs(s), relation)
            if s > 0:
                hits.append(i)
        return tuple(hits)

    def most(self, relation: str, pool: tuple[int, ...], anchors: tuple[int, ...],
             superlative: bool = False) -> int:
        """The member of ``pool`` with the largest measure (anchors are never candidates). For
        a superlative, neither is another match of an anchor's definite description over the
        whole scene (``scene_definites``: "the closest object to the clock" is not a second
        instance labelled clock, since "the clock" says there is one; "the cup in the kitchen"
        says nothing of the cups elsewhere), while any other is left."""
        anchor_inst = tuple(self._inst[a] for a in anchors)
        cands = [i for i in pool if i not in anchors]
        if superlative:
            named = [w for w in self.scene_definites if any(self.matches(a, w) for a in anchors)]
            cands = [i for i in cands if not any(self.matches(i, w) for w in named)] or cands
        if superlative and relation in ("left", "right"):
            front = []
            for i in cands:
                forward = lateral_offset(self._inst[i], *anchor_inst)[1]
                self.note_margin(abs(forward))
                if forward > 0:
                    front.append(i)
            cands = front
        if not cands:
            raise ExecutionError(f"nothing to compare for {relation!r}")
        scored = sorted(((float(self.backend.measure(relation, self._inst[i], anchor_inst)), i)
                         for i in cands), reverse=True)
        if len(scored) > 1:
            self.note_margin(scored[0][0] - scored[1][0])
        return scored[0][1]


def _summary(kind: str, value: Any, ctx: ExecutionContext, presumed: bool = False
             ) -> tuple[Any, str]:
    """A step's value as the trace keeps it and a line for people; ``presumed``: the step
    presumed its object (said only there, not where a later step finds it as what it is)."""
    if kind == "objects":
        labels = [ctx.instance(i).label for i in value]
        return list(value), f"{len(value)} object(s)" + (f": {', '.join(labels)}" if labels else "")
    if kind == "object":
        label = ctx.instance(value).label
        if presumed and value in ctx.presumed:
            return value, (f"object {value} ({label}), taken as the {ctx.presumed[value]}: none "
                           f"was found, and it is the most {ctx.presumed[value]}-like")
        return value, f"object {value} ({label})"
    if kind == "rooms":
        return list(value), f"{len(value)} room(s)" + (
            f": {', '.join(ctx.room(r).type for r in value)}" if value else "")
    if kind == "bool":
        return bool(value), "yes" if value else "no"
    return value, str(value)


def answer_text(kind: str, value: Any) -> str:
    """The one-word answer of a final value."""
    if kind == "bool":
        return "yes" if value else "no"
    return str(value)


def execute(program: Program, view: SceneView, relations: "str | RelationBackend" = "geometric",
            require_margin: "float | Mapping[str, float] | None" = None,
            definite: str = "strict", presume: bool = False) -> ExecutionResult:
    """Run ``program`` on ``view``.

    Parameters
    ----------
    program : a :class:`Program`; it is validated first (:class:`ProgramError` if malformed).
    view : the scene (ground truth through :class:`GroundTruthView`, or a grounded scene).
    relations : the relation back-end, by registered name or as an object.
    require_margin : see the module docstring (ambiguity control); None disables it.
    definite : "strict", "largest" or "likeliest", what GET_INSTANCE does when several objects
        match (see the module docstring).
    presume : whether GET_INSTANCE of an empty set takes the object the description most
        likely means (presupposition, see the module docstring); off for ground truth.

    Raises
    ------
    ExecutionError : the program cannot be answered here (no or several objects where one is
        meant); AmbiguousError with ``require_margin``.
    """
    types = program.validate()
    ctx = ExecutionContext(view, get_relation_backend(relations), require_margin, definite,
                           presume)
    steps = program.steps
    described = [steps[t.inputs[0]] for t in steps
                 if t.op == "GET_INSTANCE" and steps[t.inputs[0]].op == "FILTER"]
    ctx.definites = frozenset(normalize_concept(f.args[0]) for f in described)
    ctx.scene_definites = frozenset(normalize_concept(f.args[0]) for f in described
                                    if not f.inputs)
    outs: list[Output] = []
    trace: list[TraceStep] = []
    for i, step in enumerate(steps):
        ctx.input_types = tuple(types[j] for j in step.inputs)
        ctx.input_outputs = tuple(outs[j] for j in step.inputs)
        before = ctx.presumptions
        out = OPERATORS[step.op].fn(ctx, tuple(outs[j].value for j in step.inputs), step.args)
        outs.append(out)
        value, summary = _summary(types[i], out.value, ctx, ctx.presumptions > before)
        trace.append(TraceStep(i, step.op, step.args, step.inputs, types[i], value, summary))

    objects: set[int] = set()
    rooms: set[int] = set()

    def collect(i: int) -> None:
        out = outs[i]
        if out.objects is not None or out.rooms is not None:
            objects.update(out.objects or ())
            rooms.update(out.rooms or ())
        elif types[i] == "object":
            objects.add(out.value)
        elif types[i] == "objects":
            objects.update(out.value)
        elif types[i] == "rooms":
            rooms.update(out.value)
        else:
            for j in program.steps[i].inputs:
                collect(j)

    collect(len(outs) - 1)
    return ExecutionResult(answer_text(types[-1], outs[-1].value), tuple(trace),
                           tuple(sorted(objects)), tuple(sorted(rooms)), ctx.margin,
                           tuple(sorted(ctx.presumed.items())))
