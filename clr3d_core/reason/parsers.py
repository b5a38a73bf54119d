"""The registry of question parsers, selectable by name.

A parser is ``fn(question: str) -> Program`` that raises
:class:`~clr3d_core.reason.phrases.ParseError` (an :class:`~clr3d_core.errors.InputError`) for a
question it cannot read. "grammar" (:func:`clr3d_core.reason.grammar.parse`) is registered
here, and "lstm" (:mod:`clr3d_core.reason.seq2seq`, the shipped weights, loaded on first use).
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import InputError
from .program import Program

Parser = Callable[[str], Program]
_PARSERS: dict[str, tuple[Callable[[], Parser], str]] = {}


def register_parser(name: str, factory: Callable[[], Parser], doc: str) -> None:
    """Make a parser selectable by ``name``; ``factory()`` returns it (may load weights)."""
    _PARSERS[name] = (factory, doc)


def parsers() -> dict[str, str]:
    """Registered parser names -> one-line descriptions."""
    return {name: doc for name, (_, doc) in _PARSERS.items()}


def get_parser(name: str = "grammar") -> Parser:
    """The parser registered as ``name``; :class:`InputError` listing the known ones otherwise."""
    try:
        factory, _ = _PARSERS[name]
    except KeyError:
        raise InputError(f"unknown parser {name!r}; registered: {', '.join(_PARSERS)}") from None
    return factory()


def parse_question(question: str, parser: str = "grammar") -> Program:
    """Parse ``question`` with the parser registered as ``parser``."""
    return get_parser(parser)(question)


def _grammar() -> Parser:
    from .grammar import parse

    return parse


register_parser("grammar", _grammar,
                "rule parser covering every question template, multi-word and unseen concepts")


def _lstm() -> Parser:
    from .seq2seq import shipped_parser

    return shipped_parser()


register_parser("lstm", _lstm,
                "the paper's LSTM seq2seq parser (attention, copied concept words), shipped "
                "weights")
