"""Dataclass fields that carry a help string: how every stage config documents its options.

:func:`option` is a :func:`dataclasses.field` with ``metadata["help"]``; the CLI and the GUI read
that text (``field.metadata["help"]``) to explain each option.
"""

from __future__ import annotations

from dataclasses import field
from typing import Any


def option(default: Any, help: str) -> Any:
    """A dataclass field with ``default`` and the help text ``help`` in its metadata.

    Raises
    ------
    TypeError
        When ``default`` is a list, dict or set: a shared mutable default; use a tuple or a
        frozen value instead.
    """
    if isinstance(default, (list, dict, set)):
        raise TypeError(f"option {help!r}: mutable default {default!r}; use a tuple")
    return field(default=default, metadata={"help": help})
