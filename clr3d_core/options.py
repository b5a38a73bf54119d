"""Dataclass fields that carry a help string: how every stage config documents its options.

:func:`option` is a :func:`dataclasses.field` with ``metadata["help"]``; the CLI and the GUI read
that text (``field.metadata["help"]``) to explain each option.
"""

from __future__ import annotations

import dataclasses
import json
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


def config_key(config: Any) -> dict:
    """A (frozen dataclass) config as the plain JSON dict a cache key compares: what
    ``json.loads`` gives back for it (tuples become lists), so a key read back from a file
    equals the key computed now."""
    return json.loads(json.dumps(dataclasses.asdict(config)))
