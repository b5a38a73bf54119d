"""The workstation window, offscreen: open a scene, browse frames, errors as messages."""

import os
import subprocess
import sys

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")

from PySide6.QtCore import QSettings  # noqa: E402

from app.window import MainWindow  # noqa: E402


@pytest.fixture
def window(qtbot, tmp_path):
    settings = QSettings(str(tmp_path / "settings.ini"), QSettings.Format.IniFormat)
    win = MainWindow(settings=settings)
    qtbot.addWidget(win)
    win.show()
    return win


def _info(win) -> dict[str, str]:
    return {win.info.item(r, 0).text(): win.info.item(r, 1).text() for r in range(win.info.rowCount())}


def test_open_scene_fills_info_and_frames(window, qtbot, tiny_scene):
    root = tiny_scene(n=4)
    # the window's own slots are connected before the job starts, so wait on its state
    window.open_scene(root)
    qtbot.waitUntil(lambda: window.scene is not None, timeout=10000)
    info = _info(window)
    assert info["layout"] == "transforms"
    assert info["frames"] == "4"
    assert window.frames.slider.maximum() == 3
    first = window.frames.image.pixmap().toImage()
    window.frames.slider.setValue(2)
    assert "frame 3/4" in window.frames.caption.text()
    assert window.frames.image.pixmap().toImage() != first
    assert window.recent_scenes()[0] == str(root)


def test_bad_folder_is_a_message_not_a_crash(window, qtbot, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    window.open_scene(empty)
    qtbot.waitUntil(lambda: window.last_error is not None, timeout=10000)
    assert str(empty) in window.last_error
    assert window.scene is None


def test_scripted_screenshot(tiny_scene, tmp_path):
    root = tiny_scene(n=2)
    out = tmp_path / "shot.png"
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", XDG_CONFIG_HOME=str(tmp_path / "cfg"))
    proc = subprocess.run([sys.executable, "-m", "app.main", "--scene", str(root),
                           "--screenshot", str(out)], capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    with Image.open(out) as im:
        assert im.width > 300 and im.height > 200


def test_gui_help_needs_no_display():
    env = {k: v for k, v in os.environ.items() if k not in ("QT_QPA_PLATFORM", "DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "app.main", "--help"], capture_output=True,
                          text=True, env=env)
    assert proc.returncode == 0
    assert "--screenshot" in proc.stdout
