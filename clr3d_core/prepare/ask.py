"""Ask a prepared scene a question: parse, execute, and say what to highlight.

:func:`ask` is what ``clr3d ask``, the GUI and the evaluation call. A question the parser cannot
read raises :class:`~clr3d_core.reason.phrases.ParseError` (its message lists questions that can
be asked); a program that cannot be answered on this scene ("the sofa" when no sofa was found)
becomes the answer ``"unknown"`` with the reason in ``error``, because a scene that lacks what a
question assumes is a wrong answer, not a crash.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..reason.executor import ExecutionError, TraceStep, execute
from ..reason.parsers import get_parser
from ..reason.program import Program
from ..reason.sceneview import SceneView
from .structures import PreparedScene

log = logging.getLogger(__name__)

UNKNOWN = "unknown"


@dataclass(frozen=True)
class Answer:
    """The answer to one question.

    answer : one word (yes/no, a number, a concept) or "unknown" (see ``error``).
    program : what the question was parsed into; None for a question the parser could not
        read (:func:`not_understood`).
    highlight : instance ids the answer is about; rooms : room ids.
    trace : every executed step; ms : parse + execute time, milliseconds.
    presumed : (instance id, concept) for each object taken to be "the <concept>" because no
        instance of that concept was found (presupposition, :mod:`clr3d_core.reason.executor`).
    unnamed : the program's concept words that name no label the view knows ("kitten": see
        :class:`~clr3d_core.prepare.view.PreparedView`), which therefore match nothing.
    """

    question: str
    answer: str
    program: Program | None
    highlight: tuple[int, ...]
    rooms: tuple[int, ...]
    trace: tuple[TraceStep, ...]
    ms: float
    error: str = ""
    presumed: tuple[tuple[int, str], ...] = ()
    unnamed: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        parsed = self.program is not None
        return {"question": self.question, "answer": self.answer,
                "program": self.program.to_dict() if parsed else None,
                "program_text": self.program.to_text() if parsed else None,
                "highlight": list(self.highlight), "rooms": list(self.rooms),
                "trace": [t.to_dict() for t in self.trace], "ms": round(self.ms, 3),
                "error": self.error, "presumed": [list(p) for p in self.presumed],
                "unnamed": list(self.unnamed)}


def not_understood(question: str, exc: Exception) -> Answer:
    """The answer "unknown" to a question the parser could not read, with its reason."""
    return Answer(question, UNKNOWN, None, (), (), (), 0.0,
                  f"not understood: {getattr(exc, 'why', exc)}")


def examples_for(prepared: PreparedScene) -> list[str]:
    """:func:`~clr3d_core.reason.examples.example_questions` written with the labels of a
    prepared scene's instances and the types of its rooms."""
    from ..reason.examples import example_questions

    return example_questions([i.label for i in prepared.instances],
                             [r.type for r in prepared.rooms])


def unnamed_concepts(program: Program, view: SceneView) -> tuple[str, ...]:
    """The concept words of ``program``'s FILTER steps that name no label of ``view``, in
    order (none for a view that does not name labels, such as ground truth)."""
    named = getattr(view, "named_label", None)
    if named is None:
        return ()
    words = dict.fromkeys(s.args[0] for s in program.steps if s.op == "FILTER")
    return tuple(w for w in words if named(w) is None)


def ask_view(view: SceneView, question: str, parser: str = "grammar",
             relations: str = "geometric", definite: str = "likeliest",
             presume: bool = True) -> Answer:
    """Answer ``question`` on any scene view (a prepared scene's or a ground-truth one).

    ``definite`` is the executor's rule for "the X" when several X were found (see
    :mod:`clr3d_core.reason.executor`): by default the most X-like (the view's likeness; the
    largest where it cannot tell), since a perceived scene may hold a stray fragment or a weakly
    labelled small object beside the real X; "largest" takes the biggest; "strict" answers such
    questions unknown.
    ``presume``: "the X" when no X was found is the object most like one (presupposition; the
    trace says so), since a question about the cup asserts there is one; False answers such
    questions unknown."""
    start = time.perf_counter()
    program = get_parser(parser)(question)
    unnamed = unnamed_concepts(program, view)
    try:
        res = execute(program, view, relations, definite=definite, presume=presume)
    except ExecutionError as exc:
        return Answer(question, UNKNOWN, program, (), (), (),
                      (time.perf_counter() - start) * 1e3, str(exc), unnamed=unnamed)
    return Answer(question, res.answer, program, res.highlight, res.rooms, res.trace,
                  (time.perf_counter() - start) * 1e3, presumed=res.presumed, unnamed=unnamed)


def answer_questions(view: SceneView, questions: Sequence[str], parser: str = "grammar",
                     relations: str = "geometric") -> list[str]:
    """One answer per question for an evaluation: a question the parser cannot read is
    answered ``"unknown"`` (a wrong answer) instead of stopping the run."""
    from ..errors import InputError

    get_parser(parser)  # an unknown parser name is the caller's error, not every question's
    out = []
    for q in questions:
        try:
            out.append(ask_view(view, q, parser, relations).answer)
        except InputError as exc:
            log.debug("unanswered %r: %s", q, exc)
            out.append(UNKNOWN)
    return out


def ask(prepared: PreparedScene, question: str, parser: str = "grammar",
        relations: str = "geometric", view: SceneView | None = None) -> Answer:
    """Answer ``question`` on ``prepared`` (``view``: a :class:`PreparedView` to reuse, so that
    its concept-matching cache carries over between questions)."""
    from .view import PreparedView

    return ask_view(view if view is not None else PreparedView(prepared), question, parser,
                    relations)
