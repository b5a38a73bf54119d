"""Fixtures of the workstation tests: a window (offscreen, private settings) showing the
synthetic prepared scene of :mod:`prepared_fixture` (two rooms: two touching chairs and a
table; a sofa and a tv), with the viewport rendering at a fixed small size."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

VIEW_SIZE = (160, 120)


def settings_at(path):
    from PySide6.QtCore import QSettings

    return QSettings(str(path), QSettings.Format.IniFormat)


@pytest.fixture
def prepared_root(tmp_path):
    """A scene folder with a current prepared cache (features "semantic"), no field."""
    from prepared_fixture import make_prepared

    root = tmp_path / "synthetic"
    make_prepared(root)
    return root


@pytest.fixture
def make_window(qtbot, tmp_path):
    """``make_window()`` -> a shown MainWindow with private settings (same file each call)."""
    from app.window import MainWindow

    def build():
        win = MainWindow(settings=settings_at(tmp_path / "settings.ini"))
        win.features.setCurrentText("semantic")
        win.viewport.fixed_size = VIEW_SIZE
        win.follow.setChecked(False)  # tests look from the default orbit unless they say so
        qtbot.addWidget(win)
        win.show()
        return win

    return build


@pytest.fixture
def window(make_window, qtbot, prepared_root):
    """The window with the synthetic prepared scene open and its first picture rendered."""
    win = make_window()
    win.open_scene(prepared_root)
    qtbot.waitUntil(lambda: win.prepared is not None, timeout=20000)
    win.viewport.render_now()
    return win


def wait_answer(qtbot, win, question: str, timeout: int = 60000):
    """Ask ``question`` through the question box and wait for the answer to show."""
    before = win.answer
    win.last_error = None
    win.question.setText(question)
    win.question.returnPressed.emit()
    qtbot.waitUntil(lambda: (win.answer is not before and win.answer is not None)
                    or win.last_error is not None, timeout=timeout)
    assert win.last_error is None, win.last_error
    win.viewport.render_now()
    return win.answer


def changed_fraction(a: np.ndarray, b: np.ndarray, threshold: int = 30) -> float:
    """Fraction of pixels whose largest channel difference exceeds ``threshold``."""
    diff = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1)
    return float((diff > threshold).mean())
