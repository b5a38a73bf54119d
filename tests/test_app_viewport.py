"""The 3D viewport of the window on the synthetic prepared scene: answers highlight, the trace
selects, layers hide, the mouse moves the camera, frames jump, a golden picture.

The golden picture ``tests/data/app_viewport_highlight.png`` is the viewport's own rendering
(160x120, default orbit, the two chairs highlighted). After an intended change of the renderer
or of the default view, regenerate it with::

    CLR3D_UPDATE_GOLDEN=1 .venv/bin/python -m pytest -q tests/test_app_viewport.py -k golden

and look at the new picture before committing it.
"""

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pytest.importorskip("PySide6")
pytest.importorskip("open3d")

from PySide6.QtCore import QPoint, Qt  # noqa: E402

from app_helpers import (VIEW_SIZE, changed_fraction, make_window,  # noqa: E402,F401
                         prepared_root, wait_answer, window)
from golden import assert_matches_golden  # noqa: E402

GOLDEN = Path(__file__).parent / "data" / "app_viewport_highlight.png"


def _instance_pixels(win, ids) -> np.ndarray:
    """(H, W) bool: pixels whose nearest vertex belongs to one of the instances ``ids``."""
    r = win.viewport.rendering
    inst = np.asarray(win.prepared.prepared.mesh.instance)
    vertex = np.asarray(r.vertex)
    return (vertex >= 0) & np.isin(inst[np.clip(vertex, 0, None)], list(ids))


def test_answer_highlights_its_instances(window, qtbot):
    window.mode.setCurrentText("colour")
    window.viewport.render_now()
    before = window.viewport.image().copy()
    answer = wait_answer(qtbot, window, "How many chairs are there?")
    assert answer.answer == "2"
    assert window.answer_panel.answer.text() == "2"
    assert window.answer_panel.trace.count() == len(answer.trace) == 2
    assert "FILTER" in window.answer_panel.trace.item(0).text()
    assert window.viewport.mode == "highlight" and window.mode.currentText() == "highlight"
    assert set(window.viewport.highlight) == {0, 1}
    after = window.viewport.image()
    chairs = _instance_pixels(window, (0, 1))
    assert chairs.sum() > 50
    diff = np.abs(after.astype(int) - before.astype(int)).max(-1)
    assert (diff[chairs] > 30).mean() > 0.5       # the chairs are lit in their colours
    rest = ~chairs & (np.asarray(window.viewport.rendering.depth) > 0)
    assert after[rest].mean() < before[rest].mean()  # the rest is dimmed


def test_clicking_a_trace_step_highlights_its_objects(window, qtbot):
    answer = wait_answer(qtbot, window, "How many chairs are close to the table?")
    assert answer.answer == "2"
    assert set(window.viewport.highlight) == {0, 1, 2}
    whole = window.viewport.image().copy()
    panel = window.answer_panel
    table_step = next(k for k, s in enumerate(answer.trace) if s.op == "FILTER"
                      and s.args == ("table",))
    item = panel.trace.item(table_step)
    rect = panel.trace.visualItemRect(item)
    qtbot.mouseClick(panel.trace.viewport(), Qt.MouseButton.LeftButton, pos=rect.center())
    assert window.viewport.highlight == (2,)
    window.viewport.render_now()
    assert changed_fraction(window.viewport.image(), whole) > 0.005
    count_step = len(answer.trace) - 1  # a number step stands for the objects it counted from
    assert set(panel.step_ids(count_step)) == {0, 1, 2}


def test_layer_toggles_hide_and_show(window):
    window.mode.setCurrentText("instance")
    window.viewport.render_now()
    shown = window.viewport.image().copy()
    sofa = _instance_pixels(window, (3,))
    assert sofa.sum() > 50
    window.layers.set_visible("instance", 3, False)
    assert window.viewport.hidden == frozenset({("instance", 3)})
    window.viewport.render_now()
    hidden = window.viewport.image()
    assert not _instance_pixels(window, (3,)).any()
    assert changed_fraction(hidden, shown) > 0.01
    window.layers.set_visible("instance", 3, True)
    window.viewport.render_now()
    assert np.array_equal(window.viewport.image(), shown)
    # hiding a whole room takes everything labelled with it out of the picture
    window.layers.set_visible("room", 1, False)
    window.viewport.render_now()
    assert not _instance_pixels(window, (3, 4)).any()


def test_mouse_orbits_pans_and_zooms(window, qtbot):
    vp = window.viewport
    start, first = vp.orbit, vp.image().copy()
    qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=QPoint(100, 100))
    qtbot.mouseMove(vp, QPoint(160, 110))
    qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=QPoint(160, 110))
    assert vp.orbit.azimuth != start.azimuth and vp.orbit.elevation != start.elevation
    assert vp.orbit.center == start.center and vp.orbit.radius == start.radius
    qtbot.waitUntil(lambda: vp.rendering is not None
                    and vp.rendering.image.shape[:2] == VIEW_SIZE[::-1], timeout=5000)
    vp.render_now()
    assert changed_fraction(vp.image(), first) > 0.05
    orbited = vp.orbit
    qtbot.mousePress(vp, Qt.MouseButton.RightButton, pos=QPoint(100, 100))
    qtbot.mouseMove(vp, QPoint(130, 100))
    qtbot.mouseRelease(vp, Qt.MouseButton.RightButton, pos=QPoint(130, 100))
    assert vp.orbit.center != orbited.center and vp.orbit.azimuth == orbited.azimuth
    radius = vp.orbit.radius
    vp.zoom(2)
    assert vp.orbit.radius < radius
    # a quick (small) picture while dragging
    vp.drag(Qt.MouseButton.LeftButton, 5, 0)
    vp.render_now(quick=True)
    assert vp.rendering.image.shape[1] < VIEW_SIZE[0]


def test_frame_selector_jumps_the_viewport_to_a_frame(window):
    from clr3d_core.render import Camera

    window.frames.slider.setValue(2)
    window.frames.look.click()
    vp = window.viewport
    vp.render_now()
    frame = window.scene.frames[2]
    expected = window.prepared.renderer.render(
        Camera.from_frame(frame).resized(*vp.render_size()), mode=vp.mode)
    assert np.array_equal(vp.image(), expected.image)
    assert window.tabs.currentIndex() == 0
    # dragging from a frame view orbits from where the frame camera is
    eye = np.asarray(frame.c2w)[:3, 3]
    vp.drag(Qt.MouseButton.LeftButton, 0, 0)
    cam = vp.camera(*vp.render_size())
    assert vp.frame_camera is None
    assert np.allclose(np.asarray(cam.c2w)[:3, 3], eye, atol=1e-6)


def test_concept_heatmap(window, qtbot):
    window.mode.setCurrentText("colour")
    window.viewport.render_now()
    before = window.viewport.image().copy()
    window.heat_concept.setText("sofa")
    window.heat_concept.returnPressed.emit()
    qtbot.waitUntil(lambda: window.viewport.heat is not None, timeout=60000)
    mesh = window.prepared.prepared.mesh
    sofa = np.asarray(mesh.concept) == list(mesh.concept_names).index("sofa")
    assert np.array_equal(window.viewport.heat > 0.5, sofa)
    assert window.mode.currentText() == "heatmap"
    window.viewport.render_now()
    sofa_px = _instance_pixels(window, (3,))
    diff = np.abs(window.viewport.image().astype(int) - before.astype(int)).max(-1)
    assert (diff[sofa_px] > 20).mean() > 0.5


def test_golden_viewport(window):
    window.viewport.set_highlight((0, 1))
    window.viewport.render_now()
    image = window.viewport.image()
    assert image.shape == (VIEW_SIZE[1], VIEW_SIZE[0], 3)
    assert_matches_golden(image, GOLDEN)


def test_a_failing_render_is_a_message(window, monkeypatch):
    def broken(*args, **kw):
        raise RuntimeError("ray casting exploded")

    shown = window.viewport.image().copy()
    monkeypatch.setattr(window.prepared.renderer, "render", broken)
    window.viewport.set_mode("depth")
    window.viewport.render_now()
    assert "ray casting exploded" in window.last_error
    assert np.array_equal(window.viewport.image(), shown)  # the last good picture stays


def test_answers_can_bring_the_best_frame_into_view(window, qtbot):
    from clr3d_core.render import Camera, visible_counts

    window.follow.setChecked(True)
    wait_answer(qtbot, window, "How many sofas are there?")
    vp = window.viewport
    assert vp.frame_camera is not None
    cameras = [Camera.from_frame(f) for f in window.scene.frames]
    sofa = window.prepared.prepared.instance(3)
    counts = visible_counts(window.prepared.renderer, cameras, sofa.points,
                            np.full(len(sofa.points), 3))
    chosen = next(k for k, c in enumerate(cameras) if c == vp.frame_camera)
    assert counts[chosen] >= 0.9 * counts.max() > 0  # (it sees a subsample of the points)
    vp.render_now()
    assert _instance_pixels(window, (3,)).sum() > 20
