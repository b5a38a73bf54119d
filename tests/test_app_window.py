"""The workstation window, offscreen: open a scene, browse frames, scripted mode, settings,
errors as messages."""

import os
import subprocess
import sys

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")

from app_helpers import make_window, prepared_root, window  # noqa: E402,F401


def _info(win) -> dict[str, str]:
    return {win.info.item(r, 0).text(): win.info.item(r, 1).text() for r in range(win.info.rowCount())}


def test_open_scene_fills_info_and_frames(make_window, qtbot, tiny_scene):
    win = make_window()
    root = tiny_scene(n=4)
    win.open_scene(root)
    qtbot.waitUntil(lambda: win.scene is not None, timeout=10000)
    info = _info(win)
    assert info["layout"] == "transforms"
    assert info["frames"] == "4"
    assert win.prepared is None and win.viewport.renderer is None
    assert "not prepared" in win.statusBar().currentMessage()
    assert win.fit_button.isEnabled()
    assert win.frames.slider.maximum() == 3
    first = win.frames.image.pixmap().toImage()
    win.frames.slider.setValue(2)
    assert "frame 3/4" in win.frames.caption.text()
    assert win.frames.image.pixmap().toImage() != first
    assert win.recent_scenes()[0] == str(root)


def test_prepared_scene_fills_layers_info_and_completion(window):
    info = _info(window)
    assert info["instances"] == "5"
    assert "living room" in info["rooms"]
    layers = window.layers
    names = [layers.item("instance", i).text(0) for i in range(5)]
    assert names == ["chair 0", "chair 1", "table 2", "sofa 3", "tv 4"]
    assert layers.item("room", 1).text(0) == "living room 1"
    assert {"chair", "sofa", "tv", "table"} <= set(window.question.concepts())
    assert window.viewport.image() is not None


def test_bad_folder_is_a_message_not_a_crash(make_window, qtbot, tmp_path):
    win = make_window()
    empty = tmp_path / "empty"
    empty.mkdir()
    win.open_scene(empty)
    qtbot.waitUntil(lambda: win.last_error is not None, timeout=10000)
    assert str(empty) in win.last_error
    assert win.scene is None


def test_asking_before_preparing_is_a_message(make_window):
    win = make_window()
    assert win.ask("How many chairs are there?") is None
    assert "Fit" in win.last_error


def test_settings_persist(make_window, qtbot, prepared_root):
    win = make_window()
    win.open_scene(prepared_root)
    qtbot.waitUntil(lambda: win.prepared is not None, timeout=20000)
    win.ask("How many chairs are there?")
    qtbot.waitUntil(lambda: win.answer is not None, timeout=60000)
    win.mode.setCurrentText("instance")
    win.close()
    again = make_window()
    assert again.recent_scenes()[0] == str(prepared_root)
    assert again.question.history[-1] == "How many chairs are there?"
    assert again.mode.currentText() == "instance"
    assert again.features.currentText() == "semantic"


def _gui(args, tmp_path, **kw):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", XDG_CONFIG_HOME=str(tmp_path / "cfg"))
    return subprocess.run([sys.executable, "-m", "app.main", *args], capture_output=True,
                          text=True, env=env, timeout=180, **kw)


def test_scripted_ask_and_screenshot(prepared_root, tmp_path):
    out = tmp_path / "shot.png"
    proc = _gui(["--scene", str(prepared_root), "--features", "semantic", "--ask",
                 "How many chairs are there?", "--screenshot", str(out)], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "How many chairs are there? -> 2" in proc.stdout
    from PIL import Image

    with Image.open(out) as im:
        assert im.width > 600 and im.height > 400


def test_scripted_failures_exit_non_zero(prepared_root, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    proc = _gui(["--scene", str(empty), "--screenshot", str(tmp_path / "a.png")], tmp_path)
    assert proc.returncode == 2
    assert str(empty) in proc.stderr
    proc = _gui(["--scene", str(prepared_root), "--features", "semantic", "--ask",
                 "purple monkey dishwasher", "--screenshot", str(tmp_path / "b.png")], tmp_path)
    assert proc.returncode == 2
    assert "cannot understand" in proc.stderr
    assert not (tmp_path / "b.png").exists()


def test_gui_help_needs_no_display():
    env = {k: v for k, v in os.environ.items() if k not in ("QT_QPA_PLATFORM", "DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "app.main", "--help"], capture_output=True,
                          text=True, env=env)
    assert proc.returncode == 0
    assert "--screenshot" in proc.stdout and "--ask" in proc.stdout


def test_window_opens_without_heavy_imports(tmp_path):
    code = ("import sys\n"
            "from PySide6.QtWidgets import QApplication\n"
            "app = QApplication([])\n"
            "from app.window import MainWindow\n"
            "w = MainWindow(); w.show(); app.processEvents()\n"
            "print(','.join(k for k in ('torch', 'open3d', 'pycolmap', 'sentence_transformers',"
            " 'trimesh') if k in sys.modules))\n")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", XDG_CONFIG_HOME=str(tmp_path / "cfg"))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""


def test_dropping_a_folder_opens_it(make_window, qtbot, prepared_root):
    from PySide6.QtCore import QMimeData, QPointF, Qt, QUrl
    from PySide6.QtGui import QDropEvent

    win = make_window()
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(prepared_root))])
    event = QDropEvent(QPointF(20, 20), Qt.DropAction.CopyAction, mime,
                       Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier)
    win.dropEvent(event)
    qtbot.waitUntil(lambda: win.prepared is not None, timeout=20000)
    assert win.scene.root == prepared_root
    assert [a.text() for a in win.recent_menu.actions()] == [str(prepared_root)]
