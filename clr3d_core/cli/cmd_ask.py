"""``clr3d ask SCENE "question" [...]``: answer questions about a scene folder.

The scene is prepared first when it has no current prepared result (see ``clr3d prepare``).
``--json`` gives, per question, ``answer``, ``program``, ``highlight`` (instance ids), ``rooms``,
``trace`` and ``ms`` (parse + execute, milliseconds).

Questions come from the command line, from ``--file`` (one per line; ``-`` reads standard
input; blank lines and lines starting with ``#`` are skipped) and, with ``--examples``, from
:func:`~clr3d_core.reason.examples.example_questions` on the scene's own labels. One question
the parser cannot read is a bad-input error (exit code 2, with examples of what can be asked);
among several, such a question is answered ``unknown`` with the reason in ``error``
(``program`` null) and the others are still answered.
"""

from __future__ import annotations

import argparse
from typing import Any

from .command import Command
from .cmd_prepare import add_prepare_options, prepared_from_args


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from ..reason.parsers import parsers
    from ..reason.relations import relation_backends

    p.add_argument("scene", help="the scene folder")
    p.add_argument("questions", nargs="*", metavar="QUESTION",
                   help="questions, e.g. 'How many chairs are there?'")
    p.add_argument("--file", metavar="FILE",
                   help="also ask the questions of this text file, one per line ('-': standard "
                        "input; blank lines and lines starting with '#' are skipped); among "
                        "several questions, one that cannot be parsed is answered 'unknown' "
                        "with the reason and the others are still answered")
    p.add_argument("--examples", action="store_true",
                   help="also ask example questions of every family written with this scene's "
                        "own labels (what can be asked, and how it is answered)")
    p.add_argument("--parser", default="grammar", choices=tuple(parsers()),
                   help="question parser (default grammar)")
    p.add_argument("--relations", default="geometric", choices=tuple(relation_backends()),
                   help="relation back-end (default geometric)")
    add_prepare_options(p)


def read_questions(path: str) -> list[str]:
    """The questions of a text file (``-``: standard input), one per line, without blank lines
    and ``#`` comments; an unreadable file is an :class:`InputError` naming it."""
    import sys
    from pathlib import Path

    from ..errors import InputError

    if path == "-":
        text = sys.stdin.read()
    else:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError("questions file not found", path) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read the questions file ({exc})", path) from None
    return [ln.strip() for ln in text.splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..errors import InputError
    from ..prepare import PreparedView, ask
    from ..prepare.ask import examples_for, not_understood

    questions = list(args.questions) + (read_questions(args.file) if args.file else [])
    if not questions and not args.examples:
        raise InputError("no question: give one or more QUESTION arguments, --file FILE or "
                         "--examples" + (f" ({args.file} has none)" if args.file else ""))
    prepared = prepared_from_args(args)
    if args.examples:
        questions += examples_for(prepared)
    view = PreparedView(prepared)
    answers = []
    for q in questions:
        try:
            answers.append(ask(prepared, q, args.parser, args.relations, view=view).to_dict())
        except InputError as exc:
            if len(questions) == 1:
                raise
            answers.append(not_understood(q, exc).to_dict())
    labels = {i.id: i.label for i in prepared.instances}
    for a in answers:
        a["highlight_labels"] = [labels[i] for i in a["highlight"] if i in labels]
    result: dict[str, Any] = {"scene": str(prepared.root), "features": prepared.features,
                              "answers": answers}
    if len(answers) == 1:
        result.update(answers[0])
    return result


def _describe(r: dict[str, Any]) -> str:
    lines = []
    for a in r["answers"]:
        lines.append(f"Q: {a['question']}\nA: {a['answer']}")
        if a["error"]:
            lines.append(f"   ({a['error']})")
        if a["highlight"]:
            shown = ", ".join(f"{label} {i}" for i, label in zip(a["highlight"],
                                                                 a["highlight_labels"]))
            lines.append(f"   about: {shown}")
        for i, concept in a["presumed"]:
            lines.append(f"   (no {concept} was found: object {i} is the most {concept}-like)")
        for word in a["unnamed"]:
            lines.append(f"   ({word!r} is no concept CLR3D knows, nor another word for one: "
                         f"nothing matches it)")
        if a["program_text"] is not None:
            lines.append(f"   program: {a['program_text']}  ({a['ms']:.1f} ms)")
    return "\n".join(lines)


COMMAND = Command(name="ask", help="answer questions about a scene folder (prepared first "
                                   "when needed)",
                  add_arguments=_add_arguments, run=_run, describe=_describe,
                  rest="questions")
