"""Tokens of the LSTM parser and the question-only baseline: questions, programs, vocabularies.

**Question tokens** (:func:`question_tokens`): the grammar parser's normalisation
(:func:`~clr3d_core.reason.phrases.normalize`: lower case, punctuation off, commas kept as
their own token, contractions expanded, polite prefixes dropped), split on white space.

**Program tokens** (:func:`program_tokens`): the answer step's tree in prefix order, one token
per operator, bracket and argument word::

    COUNT_RELATION [ close ] ( FILTER [ chair ] ( ) GET_INSTANCE ( FILTER [ coffee table ] ( ) ) )

Arguments are separated by ``,``; inputs follow in ``( ... )`` without separators. Every token
is either *structural* (an operator, a bracket, ``,`` or an argument word of a closed kind:
relation, comparative, attribute, room mode — :data:`STRUCTURAL_TOKENS`) or a *concept word*
(the words of an argument of kind ``concept``), which the parser copies from the question
instead of generating it. :func:`tokens_to_program` reads the sequence back.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from .lexicon import singularize
from .operators import ATTRIBUTES, OPERATORS, ROOM_MODES
from .phrases import normalize
from .program import Program, ProgramError, Step
from .relations import COMPARATIVES, RELATIONS

PAD, UNK, BOS, EOS = "<pad>", "<unk>", "<bos>", "<eos>"
BRACKETS = ("[", "]", "(", ")", ",")
ARG_WORDS = {"relation": tuple(RELATIONS), "comparative": tuple(COMPARATIVES),
             "attribute": ATTRIBUTES, "room_mode": ROOM_MODES}
"""The closed argument kinds and their words (``concept`` is open: copied)."""

STRUCTURAL_TOKENS: tuple[str, ...] = tuple(dict.fromkeys(
    (PAD, BOS, EOS) + tuple(OPERATORS) + BRACKETS
    + tuple(w for words in ARG_WORDS.values() for w in words)))
"""Every token the decoder generates (index = class id); concept words are copied instead."""


def question_tokens(question: str) -> list[str]:
    """The words of a question after normalisation (see the module docstring)."""
    return normalize(question).split()


def program_tokens(program: Program) -> tuple[list[str], list[bool]]:
    """The program's token sequence and, per token, whether it is a concept word (copied).

    The program need not be valid, but every operator must be registered (its argument kinds
    say which words are concepts); :class:`ProgramError` otherwise.
    """
    program._check_indices()
    tokens: list[str] = []
    concept: list[bool] = []

    def emit(tok: str, is_concept: bool = False) -> None:
        tokens.append(tok)
        concept.append(is_concept)

    def node(i: int) -> None:
        s = program.steps[i]
        op = OPERATORS.get(s.op)
        if op is None:
            raise ProgramError(f"step {i}: unknown operator {s.op!r}")
        if len(s.args) != len(op.arg_kinds):
            raise ProgramError(f"step {i} ({s.op}): takes {len(op.arg_kinds)} argument(s), "
                               f"got {list(s.args)}")
        emit(s.op)
        if s.args:
            emit("[")
            for k, (kind, arg) in enumerate(zip(op.arg_kinds, s.args)):
                if k:
                    emit(",")
                if kind == "concept":
                    words = arg.split()
                    if not words:
                        raise ProgramError(f"step {i} ({s.op}): empty concept")
                    for w in words:
                        emit(w, True)
                else:
                    emit(arg)
            emit("]")
        emit("(")
        for j in s.inputs:
            node(j)
        emit(")")

    node(len(program.steps) - 1)
    return tokens, concept


def tokens_to_program(tokens: Sequence[str]) -> Program:
    """Read a program token sequence (:func:`program_tokens`) back into a :class:`Program`.

    Concept arguments (by the operator's argument kinds) are put in the singular, as the
    grammar parser does. Raises :class:`ProgramError` where the sequence is malformed.
    """
    toks = list(tokens)
    pos = 0
    steps: list[Step] = []

    def fail(what: str) -> ProgramError:
        return ProgramError(f"program tokens {' '.join(toks)!r}: {what} at token {pos}")

    def take() -> str:
        nonlocal pos
        if pos >= len(toks):
            raise fail("unexpected end")
        pos += 1
        return toks[pos - 1]

    def node() -> int:
        name = take()
        op = OPERATORS.get(name)
        if op is None:
            raise fail(f"expected an operator, got {name!r}")
        args: list[str] = []
        if op.arg_kinds:
            if take() != "[":
                raise fail(f"{name} needs '['")
            words: list[str] = []
            while True:
                t = take()
                if t in (",", "]"):
                    if not words:
                        raise fail("empty argument")
                    args.append(" ".join(words))
                    words = []
                    if t == "]":
                        break
                elif t in BRACKETS:
                    raise fail(f"unexpected {t!r} in arguments")
                else:
                    words.append(t)
            if len(args) != len(op.arg_kinds):
                raise fail(f"{name} takes {len(op.arg_kinds)} argument(s), got {args}")
            args = [singularize(a) if kind == "concept" else a
                    for kind, a in zip(op.arg_kinds, args)]
        if take() != "(":
            raise fail(f"{name} needs '('")
        inputs: list[int] = []
        while pos < len(toks) and toks[pos] != ")":
            inputs.append(node())
        take()
        steps.append(Step(name, tuple(inputs), tuple(args)))
        return len(steps) - 1

    node()
    if pos != len(toks):
        raise fail("unexpected tokens after the program")
    return Program(tuple(steps))


def copy_matches(word: str, source: Sequence[str]) -> list[int]:
    """Source positions a concept word can be copied from (the word itself or its plural)."""
    return [i for i, s in enumerate(source) if s == word or singularize(s) == word]


@dataclass(frozen=True)
class Vocabulary:
    """Words -> ids; id 0 is ``<pad>``, id 1 ``<unk>`` (unknown words)."""

    words: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.words[:2] != (PAD, UNK):
            raise ValueError("a vocabulary starts with <pad>, <unk>")
        object.__setattr__(self, "_index", {w: i for i, w in enumerate(self.words)})

    @staticmethod
    def build(sentences: Iterable[Sequence[str]], min_count: int = 1) -> "Vocabulary":
        """The words seen at least ``min_count`` times, most frequent first (ties: a-z)."""
        counts = Counter(w for s in sentences for w in s)
        kept = sorted((w for w, c in counts.items() if c >= min_count and w not in (PAD, UNK)),
                      key=lambda w: (-counts[w], w))
        return Vocabulary((PAD, UNK, *kept))

    def __len__(self) -> int:
        return len(self.words)

    def __contains__(self, word: str) -> bool:
        return word in self._index  # type: ignore[attr-defined]

    def ids(self, words: Sequence[str]) -> list[int]:
        index = self._index  # type: ignore[attr-defined]
        return [index.get(w, 1) for w in words]
