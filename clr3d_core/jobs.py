"""Progress reporting and cancellation for long jobs, independent of any UI toolkit.

A long job takes ``progress: Progress | None`` and ``cancel: CancelToken | None``. It calls
``progress(done, total, message)`` as it goes and ``cancel.check()`` at safe points, which
raises :class:`~clr3d_core.errors.Cancelled`. The CLI turns progress into a bar on stderr; the
GUI forwards it from a worker thread.
"""

from __future__ import annotations

import threading
from typing import Protocol

from .errors import Cancelled


class Progress(Protocol):
    """Callback ``progress(done, total, message)``; ``total`` may change between calls."""

    def __call__(self, done: int, total: int, message: str = "") -> None: ...


class CancelToken:
    """A thread-safe flag that a job polls; ``cancel()`` may be called from any thread."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def cancel(self) -> None:
        self._event.set()

    @property
    def cancelled(self) -> bool:
        return self._event.is_set()

    def check(self) -> None:
        """Raise :class:`Cancelled` if cancellation was requested."""
        if self._event.is_set():
            raise Cancelled("cancelled")


def report(progress: Progress | None, done: int, total: int, message: str = "") -> None:
    """Call ``progress`` if one was given."""
    if progress is not None:
        progress(done, total, message)


def check(cancel: CancelToken | None) -> None:
    """Raise :class:`Cancelled` if ``cancel`` was given and is set."""
    if cancel is not None:
        cancel.check()
