"""Part names that are safe file names and glTF node names on every platform.

A part is named ``<label>_<id>`` (``chair_3``, ``bedroom_1``) or ``concept_<word>``
(``concept_sofa``); :func:`safe_name` keeps ASCII letters, digits, ``-`` and ``_`` (everything
else becomes ``_``, lower case), and :func:`unique_names` appends ``_2``, ``_3`` ... when two parts
would share a name.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

_UNSAFE = re.compile(r"[^a-z0-9_-]+")
_WINDOWS_RESERVED = frozenset({"con", "prn", "aux", "nul", *(f"com{i}" for i in range(1, 10)),
                               *(f"lpt{i}" for i in range(1, 10))})
MAX_LENGTH = 80


def safe_name(text: str, fallback: str = "part") -> str:
    """``text`` as a lower-case name of ``[a-z0-9_-]`` characters, at most 80 long.

    Runs of other characters (spaces, slashes, dots, accents) become one ``_``; leading and
    trailing ``_``/``-`` are dropped; an empty result is ``fallback``; names Windows reserves
    (``con``, ``nul``, ...) get a trailing ``_``.
    """
    name = _UNSAFE.sub("_", str(text).lower()).strip("_-")[:MAX_LENGTH].strip("_-")
    if not name:
        name = fallback
    if name in _WINDOWS_RESERVED:
        name += "_"
    return name


def unique_names(names: Iterable[str]) -> list[str]:
    """``names`` in order, the second and later copies of a name suffixed ``_2``, ``_3``, ..."""
    taken: set[str] = set()
    out = []
    for name in names:
        candidate, k = name, 2
        while candidate in taken:
            candidate, k = f"{name}_{k}", k + 1
        taken.add(candidate)
        out.append(candidate)
    return out
