"""The project's exceptions.

Every error a user can fix (a bad scene folder, a bad argument) is an :class:`InputError`; its
message names the file and the problem. The CLI maps ``InputError`` to exit code 2 and every
other exception to exit code 1.
"""

from __future__ import annotations

from pathlib import Path


class Clr3dError(Exception):
    """Base class of all CLR3D errors."""


class InputError(Clr3dError):
    """Bad input that the user can fix; ``path`` is the offending file or folder, if any."""

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else None
        super().__init__(f"{path}: {message}" if path is not None else message)


class SceneError(InputError):
    """A scene folder (or a file inside it) is missing, malformed or inconsistent."""


class OutputExistsError(InputError):
    """An output already exists and the user did not ask to overwrite it."""


class Cancelled(Clr3dError):
    """A long job was cancelled through its :class:`~clr3d_core.jobs.CancelToken`."""
