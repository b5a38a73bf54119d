"""Reading JSON files of a scene folder, with errors that name the file, line and column.

The small typed accessors (:func:`get_float`, :func:`get_int`, :func:`get_matrix`, ...) check one
field of a parsed JSON object and raise :class:`~clr3d_core.errors.SceneError` naming the file and
the field (``where`` says which entry, e.g. ``"frames[3]"``) when it is missing or of the wrong type.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SceneError

_MISSING = object()


def read_json(path: str | Path) -> Any:
    """Parse the JSON file ``path``.

    Raises
    ------
    SceneError
        The file is missing, unreadable, not UTF-8, or not valid JSON (the message gives the line
        and column of the syntax error).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError("file not found", path) from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"not a UTF-8 text file ({exc.reason} at byte {exc.start})", path) from None
    except OSError as exc:
        raise SceneError(f"cannot read file: {exc.strerror or exc}", path) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}",
                         path) from None


def _label(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def expect_dict(value: Any, path: Path, where: str = "") -> dict:
    """``value`` if it is a JSON object, else SceneError."""
    if not isinstance(value, dict):
        raise SceneError(f"{where or 'top level'} must be a JSON object, got {_kind(value)}", path)
    return value


def expect_list(value: Any, path: Path, where: str) -> list:
    """``value`` if it is a JSON array, else SceneError."""
    if not isinstance(value, list):
        raise SceneError(f"{where} must be a JSON array, got {_kind(value)}", path)
    return value


def _kind(value: Any) -> str:
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(value), "a number")


def _number(value: Any, path: Path, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{label} must be a number, got {_kind(value)}", path)
    if not math.isfinite(value):
        raise SceneError(f"{label} must be finite, got {value}", path)
    return float(value)


def get_float(obj: dict, key: str, path: Path, where: str = "", default: Any = _MISSING) -> Any:
    """``obj[key]`` as a finite float; ``default`` when absent (SceneError when no default)."""
    if key not in obj or obj[key] is None:
        if default is _MISSING:
            raise SceneError(f"{_label(where, key)} is missing", path)
        return default
    return _number(obj[key], path, _label(where, key))


def get_int(obj: dict, key: str, path: Path, where: str = "", default: Any = _MISSING) -> Any:
    """``obj[key]`` as an int (a float with an integral value is accepted)."""
    if key not in obj or obj[key] is None:
        return get_float(obj, key, path, where, default)  # the default, or "is missing"
    value = get_float(obj, key, path, where)
    if value != int(value):
        raise SceneError(f"{_label(where, key)} must be an integer, got {value}", path)
    return int(value)


def get_str(obj: dict, key: str, path: Path, where: str = "", default: Any = _MISSING) -> Any:
    """``obj[key]`` as a non-empty string."""
    if key not in obj or obj[key] is None:
        if default is _MISSING:
            raise SceneError(f"{_label(where, key)} is missing", path)
        return default
    value = obj[key]
    if not isinstance(value, str) or not value:
        raise SceneError(f"{_label(where, key)} must be a non-empty string, got {_kind(value)}",
                         path)
    return value


def as_array(value: Any, shape: tuple[int, ...], path: Path, label: str) -> np.ndarray:
    """A nested JSON list as a float64 array of ``shape``; NaN/inf are kept (callers check).

    JSON has no NaN, but Python's ``json`` accepts the tokens ``NaN`` and ``Infinity``, which other
    tools write; they are rejected by the pose checks with a message naming the frame.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{label} must be a {'x'.join(map(str, shape))} array of numbers",
                         path) from None
    if arr.shape != shape:
        raise SceneError(f"{label} must have shape {'x'.join(map(str, shape))}, got "
                         f"{'x'.join(map(str, arr.shape)) or 'a scalar'}", path)
    return arr
