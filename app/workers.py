"""Run core jobs off the GUI thread and hand their results back as Qt signals.

A :class:`Job` wraps a plain callable ``fn(progress, cancel) -> result``; the core never sees Qt.
Its signals arrive on the GUI thread (queued connections), so slots may touch widgets.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from clr3d_core.errors import Cancelled
from clr3d_core.jobs import CancelToken

log = logging.getLogger(__name__)


class JobSignals(QObject):
    progress = Signal(int, int, str)
    finished = Signal(object)
    failed = Signal(str)
    cancelled = Signal()


class Job(QRunnable):
    """One background job; keep a reference to ``signals`` while it runs."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        super().__init__()
        self.fn = fn
        self.signals = JobSignals()
        self.cancel_token = CancelToken()

    def run(self) -> None:  # runs on a pool thread
        try:
            result = self.fn(self._progress, self.cancel_token)
        except Cancelled:
            self.signals.cancelled.emit()
        except Exception as exc:  # noqa: BLE001 - every failure becomes a message in the window
            log.debug("job failed", exc_info=True)
            self.signals.failed.emit(str(exc))
        else:
            self.signals.finished.emit(result)

    def _progress(self, done: int, total: int, message: str = "") -> None:
        self.signals.progress.emit(int(done), int(total), message)


def start(job: Job) -> Job:
    QThreadPool.globalInstance().start(job)
    return job
