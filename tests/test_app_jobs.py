"""Long jobs of the window: Fit with progress and Cancel, export, question history and
completion, errors shown as messages.

Fitting a real field takes minutes, so these tests replace ``clr3d_core.prepare.prepare_scene``
(what the window's Fit runs in its worker) by a job that reports progress, honours the cancel
token and returns the synthetic prepared scene; what is tested is the window's handling.
"""

import json
import os
import threading

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")

from PySide6.QtCore import Qt  # noqa: E402

from app_helpers import make_window, prepared_root, wait_answer, window  # noqa: E402,F401


class FakePrepare:
    """Stands in for ``prepare_scene``: ``steps`` progress reports, each waiting on ``gate``."""

    def __init__(self, steps: int = 1000) -> None:
        self.steps = steps
        self.gate = threading.Event()
        self.calls: list[dict] = []
        self.reached = threading.Event()

    def __call__(self, scene, features="lseg", method="default", preset="fast", iterations=None,
                 force=False, progress=None, cancel=None):
        from clr3d_core.prepare import load_prepared

        self.calls.append({"features": features, "preset": preset, "force": force})
        for i in range(self.steps):
            cancel.check()
            progress(i, self.steps, "fitting")
            if i == 3:
                self.reached.set()
            if i >= 3:
                self.gate.wait(0.01)
        return load_prepared(scene.root, features)


@pytest.fixture
def fake_prepare(monkeypatch):
    import clr3d_core.prepare

    fake = FakePrepare()
    monkeypatch.setattr(clr3d_core.prepare, "prepare_scene", fake)
    return fake


def test_cancel_of_a_fit_leaves_the_window_usable(window, qtbot, fake_prepare):
    previous = window.prepared
    job = window.fit(force=True)
    assert job is not None and window.busy()
    assert window.cancel_button.isVisibleTo(window) and not window.fit_button.isEnabled()
    assert window.fit() is None  # one fit at a time
    qtbot.waitUntil(lambda: fake_prepare.reached.is_set() and window.progress.value() >= 3,
                    timeout=10000)
    assert window.progress.maximum() == fake_prepare.steps
    # the window stays responsive while the fit runs: questions are answered meanwhile
    assert wait_answer(qtbot, window, "How many chairs are there?").answer == "2"
    window.cancel_button.click()
    qtbot.waitUntil(lambda: not window.busy(), timeout=10000)
    assert fake_prepare.calls == [{"features": "semantic", "preset": "fast", "force": True}]
    assert "cancelled" in window.statusBar().currentMessage()
    assert window.prepared is previous
    assert window.fit_button.isEnabled() and not window.cancel_button.isVisibleTo(window)
    assert wait_answer(qtbot, window, "How many tables are there?").answer == "1"


def test_fit_completes_and_shows_the_new_result(window, qtbot, fake_prepare):
    fake_prepare.steps = 6
    previous = window.prepared
    window.fit()
    qtbot.waitUntil(lambda: not window.busy(), timeout=10000)
    assert window.prepared is not previous and window.prepared is not None
    assert window.viewport.renderer is window.prepared.renderer
    assert "Prepared" in window.statusBar().currentMessage()


def test_failed_fit_is_a_message(window, qtbot, monkeypatch):
    import clr3d_core.prepare
    from clr3d_core.errors import SceneError

    def broken(scene, **kw):
        raise SceneError("no depth and no poses", scene.root / "transforms.json")

    monkeypatch.setattr(clr3d_core.prepare, "prepare_scene", broken)
    previous = window.prepared
    window.fit()
    qtbot.waitUntil(lambda: not window.busy(), timeout=10000)
    assert "no depth and no poses" in window.last_error
    assert "transforms.json" in window.last_error
    assert window.prepared is previous


def test_unreadable_question_is_a_message(window, qtbot):
    window.ask("purple monkey dishwasher")
    qtbot.waitUntil(lambda: window.last_error is not None, timeout=60000)
    assert "cannot understand" in window.last_error
    assert "How many chairs are there?" in window.answer_panel.program.text()
    assert window.answer is None


def test_unanswerable_question_says_why(window, qtbot):
    answer = wait_answer(qtbot, window, "What is on top of the chair?")
    assert answer.error
    assert answer.error in window.answer_panel.program.text()


def test_a_word_for_nothing_known_is_said_so(window, qtbot):
    answer = wait_answer(qtbot, window, "How many kittens are there?")
    assert answer.answer == "0" and answer.unnamed == ("kitten",)
    assert "'kitten' is no concept CLR3D knows" in window.answer_panel.program.text()


def test_question_history_and_completion(window, qtbot):
    box = window.question
    wait_answer(qtbot, window, "How many chairs are there?")
    wait_answer(qtbot, window, "How many sofas are there?")
    box.clear()
    qtbot.keyClicks(box, "draft")
    qtbot.keyClick(box, Qt.Key.Key_Up)
    assert box.text() == "How many sofas are there?"
    qtbot.keyClick(box, Qt.Key.Key_Up)
    assert box.text() == "How many chairs are there?"
    qtbot.keyClick(box, Qt.Key.Key_Down)
    qtbot.keyClick(box, Qt.Key.Key_Down)
    assert box.text() == "draft"
    box.clear()
    qtbot.keyClicks(box, "Is there a so")
    assert box.completer_.completionPrefix() == "so"
    options = [box.completer_.completionModel().index(i, 0).data()
               for i in range(box.completer_.completionCount())]
    assert "sofa" in options
    # picking the word in the popup with Return completes it without asking the question
    assert box.completer_.popup().isVisible()
    popup = box.completer_.popup()
    row = options.index("sofa")
    popup.setCurrentIndex(box.completer_.completionModel().index(row, 0))
    asked = []
    box.asked.connect(asked.append)
    qtbot.keyClick(popup, Qt.Key.Key_Return)
    assert box.text() == "Is there a sofa" and asked == []
    qtbot.wait(10)
    qtbot.keyClick(box, Qt.Key.Key_Return)
    assert asked == ["Is there a sofa"]


def test_export_writes_meshes_and_refuses_to_overwrite(window, qtbot, tmp_path):
    pytest.importorskip("trimesh")
    from app.export_dialog import ExportChoice, ExportDialog

    dialog = ExportDialog(str(tmp_path / "out"), "instance", "glb", window)
    dialog.by.setCurrentText("room")
    choice = dialog.choice()
    assert (choice.by, choice.fmt, choice.force) == ("room", "glb", False)
    results = []
    window.export(choice, on_done=results.append)
    qtbot.waitUntil(lambda: bool(results), timeout=30000)
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["by"] == "room" and manifest["format"] == "glb"
    assert {p["id"] for p in manifest["parts"] if not p["background"]} == {0, 1}
    assert "Exported" in window.statusBar().currentMessage()
    window.last_error = None
    window.export(ExportChoice(tmp_path / "out", "room", "glb", False))
    qtbot.waitUntil(lambda: window.last_error is not None, timeout=30000)
    assert "exists" in window.last_error
    assert window.settings.value("export/by") == "room"


def test_screenshot_and_view_picture(window, tmp_path):
    from PIL import Image

    window.save_screenshot(tmp_path / "window.png")
    with Image.open(tmp_path / "window.png") as im:
        assert (im.width, im.height) == (window.width(), window.height())
    window.mode.setCurrentText("instance")
    window.viewport.render_now()
    window.save_view_picture(tmp_path / "view.png")
    with Image.open(tmp_path / "view.png") as im:
        assert im.width >= 160 and im.height > 120  # the picture plus its legend strip


@pytest.mark.slow
def test_real_fit_prepares_a_generated_room(make_window, qtbot, tmp_path):
    """No stand-in: Fit runs ``prepare_scene`` on a tiny generated room (a depth-initialised
    field with no photometric steps, coarse voxels), then the room answers and renders."""
    pytest.importorskip("open3d")
    from clr3d_core.cli import main as cli

    root = tmp_path / "room"
    assert cli.main(["generate", str(root), "--level", "single-room", "--seed", "5",
                     "--views", "8", "--size", "48x36"]) == 0
    win = make_window()
    win.settings.setValue("fit/iterations", 0)
    win.settings.setValue("fit/voxel_size", 0.08)
    win.open_scene(root)
    qtbot.waitUntil(lambda: win.scene is not None, timeout=20000)
    assert win.prepared is None
    win.fit()
    qtbot.waitUntil(lambda: not win.busy(), timeout=240000)
    assert win.last_error is None
    assert win.prepared is not None and win.prepared.prepared.instances
    assert (root / ".clr3d" / "field" / "field.npz").is_file()
    assert win.viewport.image() is not None and win.viewport.renders >= 1
    # the concept heatmap grounds the word in the fused feature grid of the fitted field
    win.show_heat("wall")
    qtbot.waitUntil(lambda: win.viewport.heat is not None or win.last_error is not None,
                    timeout=240000)
    assert win.last_error is None, win.last_error
    heat = win.viewport.heat
    assert heat.shape == (win.prepared.prepared.mesh.n_vertices,)
    assert 0.0 <= heat.min() and heat.max() <= 1.0 and heat.max() > 0.5
    assert (root / ".clr3d" / "features" / "semantic.npz").is_file()
    answer = wait_answer(qtbot, win, "What is the largest object?")
    assert answer.answer and win.answer_panel.answer.text() == answer.answer
    assert win.answer_panel.trace.count() == len(answer.trace) > 0


def test_examples_menu_asks_questions_written_with_the_scenes_labels(window, qtbot):
    actions = window.examples.menu().actions()
    assert window.examples.isEnabled() and len(actions) >= 3
    texts = [a.text() for a in actions]
    assert "How many chairs are there?" in texts
    before = window.answer
    actions[0].trigger()
    qtbot.waitUntil(lambda: window.answer is not before and window.answer is not None,
                    timeout=60000)
    assert window.answer.question == texts[0] and window.answer.answer == "2"
    assert window.question.history[-1] == texts[0]
