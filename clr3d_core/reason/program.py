"""Programs: the typed, JSON-serialisable form a question is parsed into.

A :class:`Program` is a list of :class:`Step` s in execution order; each step applies one
operator (:mod:`clr3d_core.reason.operators`) to the outputs of earlier steps (``inputs`` are
step indices) with literal arguments (``args``: concept words, relation names, modes). The last
step's output is the answer. Example, "How many chairs are close to the table?"::

    0 FILTER[table]()            -> objects
    1 GET_INSTANCE(0)            -> object
    2 FILTER[chair]()            -> objects
    3 COUNT_RELATION[close](2, 1) -> number

JSON form (``to_dict``)::

    {"format": "clr3d-program", "version": 1,
     "steps": [{"op": "FILTER", "inputs": [], "args": ["table"]}, ...]}

Text form (``to_text`` / ``from_text``), one nested expression, handy in tests and on the
command line: ``COUNT_RELATION[close](FILTER[chair](), GET_INSTANCE(FILTER[table]()))``.

Two programs mean the same when their :meth:`Program.canonical` trees are equal (step order and
unused steps do not matter).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

FORMAT = "clr3d-program"
VERSION = 1
ANSWER_TYPES = ("bool", "number", "concept")
"""Output types a whole program may end in."""


class ProgramError(InputError):
    """A program is malformed: unknown operator, wrong arguments or inputs, bad types."""


@dataclass(frozen=True)
class Step:
    """One operator application; ``inputs`` index earlier steps, ``args`` are literal words."""

    op: str
    inputs: tuple[int, ...] = ()
    args: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"op": self.op, "inputs": list(self.inputs), "args": list(self.args)}


@dataclass(frozen=True)
class Program:
    """A validated-on-demand sequence of steps; the last step gives the answer."""

    steps: tuple[Step, ...]

    # --- serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form (see the module docstring)."""
        return {"format": FORMAT, "version": VERSION, "steps": [s.to_dict() for s in self.steps]}

    @staticmethod
    def from_dict(obj: Any) -> "Program":
        """Read the JSON form (a bare list of steps is accepted too); :class:`ProgramError`."""
        if isinstance(obj, dict):
            if obj.get("format", FORMAT) != FORMAT:
                raise ProgramError(f"not a program: format is {obj.get('format')!r}, "
                                   f"expected {FORMAT!r}")
            if obj.get("version", VERSION) != VERSION:
                raise ProgramError(f"program version {obj.get('version')!r} is not supported "
                                   f"(this CLR3D reads version {VERSION})")
            obj = obj.get("steps")
        if not isinstance(obj, list) or not obj:
            raise ProgramError("a program needs a non-empty list of steps")
        steps = []
        for i, s in enumerate(obj):
            if not isinstance(s, dict) or not isinstance(s.get("op"), str):
                raise ProgramError(f"step {i}: expected an object with an 'op' string, got {s!r}")
            inputs, args = s.get("inputs", []), s.get("args", [])
            if not isinstance(inputs, list) or not all(isinstance(j, int) and not
                                                       isinstance(j, bool) for j in inputs):
                raise ProgramError(f"step {i} ({s['op']}): 'inputs' must be a list of step "
                                   f"indices, got {inputs!r}")
            if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
                raise ProgramError(f"step {i} ({s['op']}): 'args' must be a list of strings, "
                                   f"got {args!r}")
            steps.append(Step(s["op"], tuple(inputs), tuple(args)))
        return Program(tuple(steps))

    def to_text(self) -> str:
        """The nested text form of the answer step (see the module docstring)."""
        def render(i: int) -> str:
            s = self.steps[i]
            args = f"[{','.join(s.args)}]" if s.args else ""
            return f"{s.op}{args}({', '.join(render(j) for j in s.inputs)})"
        return render(len(self.steps) - 1)

    @staticmethod
    def from_text(text: str) -> "Program":
        """Parse the nested text form; :class:`ProgramError` says where it went wrong."""
        return _TextReader(text).program()

    def __str__(self) -> str:
        return self.to_text()

    # --- meaning ---------------------------------------------------------------------------
    def canonical(self) -> tuple:
        """The answer step as a nested tuple ``(op, args, (inputs...))``: equal iff same meaning."""
        def tree(i: int) -> tuple:
            s = self.steps[i]
            return (s.op, s.args, tuple(tree(j) for j in s.inputs))
        self._check_indices()
        return tree(len(self.steps) - 1)

    def same_as(self, other: "Program") -> bool:
        """Whether both programs compute the same thing (equal canonical trees)."""
        return self.canonical() == other.canonical()

    def _check_indices(self) -> None:
        if not self.steps:
            raise ProgramError("a program needs at least one step")
        for i, s in enumerate(self.steps):
            for j in s.inputs:
                if not 0 <= j < i:
                    raise ProgramError(f"step {i} ({s.op}): input {j} does not refer to an "
                                       f"earlier step (steps 0..{i - 1})")

    def validate(self) -> list[str]:
        """Check operators, arguments and types; return each step's output type.

        Raises :class:`ProgramError` naming the step and the problem (unknown operator, wrong
        number or kind of arguments, inputs of the wrong type, a final step that gives no
        answer).
        """
        from .operators import output_type

        self._check_indices()
        types: list[str] = []
        for i, s in enumerate(self.steps):
            try:
                types.append(output_type(s.op, s.args, tuple(types[j] for j in s.inputs)))
            except InputError as exc:
                raise ProgramError(f"step {i} ({s.op}): {exc}") from None
        if types[-1] not in ANSWER_TYPES:
            raise ProgramError(f"the last step ({self.steps[-1].op}) gives {types[-1]}, but a "
                               f"program must end in an answer ({', '.join(ANSWER_TYPES)})")
        return types


class _TextReader:
    """Recursive-descent reader of ``OP[arg,...](input, ...)``."""

    _NAME = re.compile(r"\s*([A-Z_]+)")

    def __init__(self, text: str) -> None:
        self.text, self.pos, self.steps = text, 0, []

    def fail(self, what: str) -> ProgramError:
        return ProgramError(f"program text {self.text!r}: {what} at character {self.pos}")

    def program(self) -> Program:
        self.node()
        if self.text[self.pos:].strip():
            raise self.fail("unexpected text after the program")
        return Program(tuple(self.steps))

    def expect(self, ch: str) -> bool:
        while self.pos < len(self.text) and self.text[self.pos].isspace():
            self.pos += 1
        if self.text.startswith(ch, self.pos):
            self.pos += 1
            return True
        return False

    def node(self) -> int:
        m = self._NAME.match(self.text, self.pos)
        if not m:
            raise self.fail("expected an operator name such as FILTER")
        self.pos = m.end()
        args: tuple[str, ...] = ()
        if self.expect("["):
            end = self.text.find("]", self.pos)
            if end < 0:
                raise self.fail("missing ']'")
            args = tuple(a.strip() for a in self.text[self.pos:end].split(","))
            self.pos = end + 1
        inputs: list[int] = []
        if self.expect("("):
            if not self.expect(")"):
                while True:
                    inputs.append(self.node())
                    if self.expect(")"):
                        break
                    if not self.expect(","):
                        raise self.fail("expected ',' or ')'")
        self.steps.append(Step(m.group(1), tuple(inputs), args))
        return len(self.steps) - 1
