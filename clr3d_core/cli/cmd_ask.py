"""``clr3d ask SCENE "question" [...]``: answer questions about a scene folder.

The scene is prepared first when it has no current prepared result (see ``clr3d prepare``).
``--json`` gives, per question, ``answer``, ``program``, ``highlight`` (instance ids), ``rooms``,
``trace`` and ``ms`` (parse + execute, milliseconds).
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
    p.add_argument("questions", nargs="+", metavar="QUESTION",
                   help="questions, e.g. 'How many chairs are there?'")
    p.add_argument("--parser", default="grammar", choices=tuple(parsers()),
                   help="question parser (default grammar)")
    p.add_argument("--relations", default="geometric", choices=tuple(relation_backends()),
                   help="relation back-end (default geometric)")
    add_prepare_options(p)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    from ..prepare import PreparedView, ask

    prepared = prepared_from_args(args)
    view = PreparedView(prepared)
    answers = [ask(prepared, q, args.parser, args.relations, view=view).to_dict()
               for q in args.questions]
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
        lines.append(f"   program: {a['program_text']}  ({a['ms']:.1f} ms)")
    return "\n".join(lines)


COMMAND = Command(name="ask", help="answer questions about a scene folder (prepared first "
                                   "when needed)",
                  add_arguments=_add_arguments, run=_run, describe=_describe)
